"""The mission sandbox: the compile policy, the pipe protocol, the child process and its limits."""
