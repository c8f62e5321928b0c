"""The robot side: the controller node, motor clients, link health. Imports no MuJoCo."""
