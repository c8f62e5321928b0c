"""Testing a controller of your own against the emulated robot, from Python or pytest.

    from hil.testing import serve_rig

    with serve_rig(duration_s=3.0, hold_s=3.0) as rig:      # the rig, in a thread, lock-step
        bus = rig.open_bus("can0")                          # a python-can bus that reaches it
        ...                                                 # your controller's frames
        print(rig.truth().joint_position_rad)               # live ground truth
    assert not rig.summary["fell"]                          # the final summary (as --json)

The `hil_rig` pytest fixture (`hil.testing.plugin`, registered through the `pytest11` entry
point) yields the same object; `@pytest.mark.hil_rig(bus="udp_multicast", duration_s=5)` sets
its arguments. `docs/testing-your-controller.md` has a complete example.
"""

from hil.testing.serve import LiveTruth, ServedRig, serve_rig

__all__ = ["LiveTruth", "ServedRig", "serve_rig"]
