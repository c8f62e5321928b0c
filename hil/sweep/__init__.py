"""`hil sweep`: many HIL runs over a grid of experiment keys, on this machine or on Ray."""
