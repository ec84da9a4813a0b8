"""MCAP logging of a task run (an observer of the machine and the control loop) and the
tools that read the logs back."""
