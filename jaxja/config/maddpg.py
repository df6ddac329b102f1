"""MADDPG's settings (the paper's by default; see jaxja/algos/maddpg.py), nested in TrainConfig
as `config.maddpg`. Each field is the flag `--maddpg-<field>`; errors name it `maddpg_<field>`.
"""

from __future__ import annotations

import dataclasses

from jaxja.config.flags import check_fields, setting

PREFIX = "maddpg_"  # the flat names of flags, sweep rows and older config files


@dataclasses.dataclass(frozen=True)
class MaddpgConfig:
    lr: float = setting(1e-2, "MADDPG learning rate (actors and critics)", bound=">0")
    buffer_episodes: int = setting(1024, "MADDPG replay size, in episodes", bound="int>=1")
    batch_size: int = setting(1024, "MADDPG gradient batch size", bound="int>=1")
    train_every: int = setting(100, "env steps per MADDPG gradient step", bound="int>=1")
    # target = (1 - tau) target + tau online: the paper's 0.99 Polyak
    tau: float = setting(0.01, "MADDPG Polyak rate of the targets", bound="[0,1]")
    gumbel_temperature: float = setting(1.0, "MADDPG Gumbel-softmax temperature", bound=">0")

    def validate(self) -> MaddpgConfig:
        """Raise ValueError naming the setting (maddpg_<field>) and what is allowed."""
        check_fields(self, PREFIX)
        return self


FIELDS = tuple(f.name for f in dataclasses.fields(MaddpgConfig))
# Options of earlier versions, removed (docs/notes.md records what they gave), with the value
# that meant "off" (None: any value, an option read only beside another's non-off value): an
# older run directory that had them off still reads.
REMOVED = {"n_step": 1, "critic_scale": 1, "advantage_alpha": 0.0, "ent_coef": 0.0,
           "critic": "action_input", "target_actions": "sample", "exploration": "gumbel",
           "epsilon": None, "actor_objective": "gumbel"}


def maddpg_field(name: str) -> str | None:
    """The MaddpgConfig field a flat name (maddpg_<field>) stands for, or None."""
    field = name[len(PREFIX):] if name.startswith(PREFIX) else None
    return field if field in FIELDS else None


def split_flat(values: dict) -> tuple[dict, dict]:
    """(the other settings, MADDPG's as fields) from flat settings with maddpg_<field> keys;
    a removed option is dropped where it is off and refused otherwise."""
    rest, maddpg = {}, {}
    for key, value in values.items():
        suffix = key[len(PREFIX):] if key.startswith(PREFIX) else None
        if suffix in FIELDS:
            maddpg[suffix] = value
        elif suffix in REMOVED:
            if REMOVED[suffix] is not None and value != REMOVED[suffix]:
                raise ValueError(f"{key}={value!r}: this option was removed (docs/notes.md "
                                 f"records what it gave); only {key}={REMOVED[suffix]!r} (off) "
                                 "is read")
        else:
            rest[key] = value
    return rest, maddpg
