# No faults: the ideal robot (every injector method returns its input).
name: none
description: no faults
