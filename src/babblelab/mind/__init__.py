"""The robot's mind: pure, seedable units with no I/O.

Every function works on arrays whose first axis is the session, so a batch of ten
thousand simulated robots and one live robot run the very same code (a live session
is a batch of one).
"""
