"""The multi-process stack: process launcher and per-instance port allocation."""
