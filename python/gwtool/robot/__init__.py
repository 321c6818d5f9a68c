"""The real system's side: the robot protocol (docs/robot.md), its client, the virtual robot, the robot
backend of GuidewireEnv, safety limits and the robot log that `gwtool calibrate` reads.

    protocol.py  message codec (version 1)          client.py   RobotClient (UDP/TCP, retries, timeouts)
    virtual.py   VirtualRobot (the simulator behind the protocol, with a camera)
    backend.py   RobotBackend (GuidewireEnv(backend="robot://HOST:PORT"))
    safety.py    SafetyConfig/SafetyGuard           config.py   RobotConfig (the env's robot= settings)
    log.py       the robot log format (writer, validated reader)
"""
