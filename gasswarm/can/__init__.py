"""The gas-sensor board's CAN facts shared by the bridge's CanSensorArray and the emulated board
(emulators/can_board.py): the DBC codec and what each sensor is. Imports only gasswarm.core."""
