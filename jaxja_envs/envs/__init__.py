"""The paper's environments and the plain Empty room."""

from jaxja_envs.envs.color_gather import ColorGather
from jaxja_envs.envs.empty import Empty
from jaxja_envs.envs.meetup import Meetup
from jaxja_envs.envs.stag_hunt import StagHunt
from jaxja_envs.envs.tasklist import TaskList

__all__ = ["ColorGather", "Empty", "Meetup", "StagHunt", "TaskList"]
