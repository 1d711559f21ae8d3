"""The runnable processes: robot agents, the supervisor, the launcher's children."""
