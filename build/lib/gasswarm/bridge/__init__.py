"""The live bridge: sensor arrays, the MAVLink vehicle link, the swarm runner and the CLI."""
