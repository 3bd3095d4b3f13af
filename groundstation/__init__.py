"""Ground-station software: the winch controller and (next) the supervisor. Never imports sim/."""
