"""The emulated robot: MuJoCo plant, emulated drivers, sensor nodes, scenario."""
