"""The class view: every trampoline of a gym on one screen, gathered over Zenoh (`trampoline class`)."""
