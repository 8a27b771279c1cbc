"""Options of the commands that read a recording, declared once.

Each is an ``Annotated`` type a command's signature uses as it is
(``topic: TopicOption = None``), so the flag, its type and its help read the same
in every command that takes it.
"""

from __future__ import annotations

from typing import Annotated

import typer

TopicOption = Annotated[str | None, typer.Option("--topic", help="ROS bag IMU topic.")]
"""``--topic``: the IMU topic of a ROS bag (default: the only sensor_msgs/Imu topic)."""

TemperatureTopicOption = Annotated[
    str | None,
    typer.Option(
        "--temperature-topic",
        help="ROS bag sensor_msgs/Temperature topic (default: found by name).",
    ),
]
"""``--temperature-topic``: the temperature topic of a ROS bag."""

TimeUnitOption = Annotated[str | None, typer.Option("--time-unit", help="s, ms, us or ns.")]
"""``--time-unit``: the unit of the recording's time column (default: stated or judged)."""
