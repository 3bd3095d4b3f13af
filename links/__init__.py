"""The links between the components: what travels over MAVLink and Zenoh, and its coding."""
