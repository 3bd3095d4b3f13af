"""The flight software: pure algorithm library (mixer, rate loop, mode controllers) and, next, the
fixed-rate process that holds them. Never imports sim/."""
