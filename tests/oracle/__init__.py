"""The independent reference of the laws and the loop, in numpy: slow, readable, written for
the tests. The product's compiled step (teleop_live/kernel) is held equal to it."""
