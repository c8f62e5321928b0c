"""µs per tick of the robot model's full computation and of one plant step, for both robots.

Run: ./dev.sh bench   (or .venv/bin/python -m bench.bench_robot_model)
"""

import numpy as np

import configs
from bench.timing import print_table, time_call_us
from controller.robot_description import load_robot_description
from controller.robot_model import RobotModel
from hil.rig.plant import Plant

ROBOTS = configs.path("robots")


def main() -> None:
    rows = []
    rng = np.random.default_rng(0)
    for name in ("rabbit", "bolt"):
        description = load_robot_description(ROBOTS / name / "robot.yaml")
        robot = RobotModel(description)
        plant = Plant(description)
        q = robot.neutral()
        v = rng.uniform(-1.0, 1.0, robot.nv)
        rows.append(
            (
                f"{name}: RobotModel.compute (nv={robot.nv})",
                time_call_us(lambda r=robot, q=q, v=v: r.compute(q, v)),
            )
        )
        if name == "rabbit":
            plant.set_state([0.0, 0.0059, 0.0, 0.1, -0.2, -0.1, 0.2])
        plant.apply_torques(np.zeros(robot.nu))
        contacts = "2 contacts" if name == "rabbit" else "no ground"
        rows.append(
            (
                f"{name}: Plant.step 1 ms ({contacts})",
                time_call_us(lambda p=plant: p.step(), repeats=5000),
            )
        )
        rows.append(
            (f"{name}: Plant.measure", time_call_us(lambda p=plant: p.measure(), repeats=5000))
        )
    print_table("robot model (Pinocchio) and plant (MuJoCo), per tick", rows)


if __name__ == "__main__":
    main()
