"""The options the commands share, so that each means one thing everywhere: which experiment,
which bus, which mode, how long (`hil run`, `hil rig`, `hil controller`, applied on top of the
experiment file); the walk's `--controller` and `--speed`; `--wiring FILE` or `--robot NAME`;
and `--json FILE`, a command's summary as one JSON document (`JsonSummary`)."""

import functools
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, TypeVar, get_args

import click

import configs
from hil.bus.ports import BusConfig, BusKind
from hil.config.experiment import Experiment, load_experiment, with_walk_defaults
from hil.files import write_json_atomically
from motor_models.config_io import check_writable, validate

F = TypeVar("F", bound=Callable[..., Any])


@dataclass(frozen=True)
class ExperimentOptions:
    """The shared options as given (None: not given)."""

    experiment_file: Path | None
    wiring: Path | None
    bus: str | None
    channels: tuple[str, ...]
    udp_port: int | None
    mode: str | None
    duration_s: float | None
    startup_timeout_s: float | None
    rt_priority: int | None
    cpus: tuple[str, ...]
    lock_memory: bool

    def load(
        self, what: str, walk: Mapping[str, object], rig: Mapping[str, object] | None = None
    ) -> Experiment:
        """The experiment with these options on top; `walk`, `rig`: that section's keys."""
        return load_with_options(
            self.experiment_file,
            self.wiring,
            self.bus,
            self.channels,
            self.udp_port,
            self.mode,
            self.startup_timeout_s,
            {"duration_s": self.duration_s, **walk},
            what,
            rig,
            scheduling_keys(self.rt_priority, self.cpus, self.lock_memory),
        )

    @property
    def names_a_bus(self) -> bool:
        return self.bus is not None or bool(self.channels) or self.udp_port is not None


_SHARED = tuple(f.name for f in fields(ExperimentOptions))

# the walk's settings, the same in `run`, `rig`, `controller` and `walk` (not given: the
# experiment's, else the walk's defaults)
duration_option = click.option(
    "--duration", "duration_s", type=float, help="Simulated seconds [default: 10]."
)
controller_option = click.option(
    "--controller", type=click.Choice(["clf", "tsc"]), help="The QP [default: tsc]."
)
speed_option = click.option(
    "--speed",
    "speed_m_s",
    type=float,
    help="Target speed, m/s [default: the experiment's, else the robot's walking defaults' "
    "(Bolt: 0.4), else 0.5].",
)


def experiment_options(command: F) -> F:
    """EXPERIMENT_FILE, --wiring, --bus, --channel, --udp-port, --mode, --duration,
    --startup-timeout, --rt-priority, --cpu, --lock-memory, handed to the command as its first
    argument, one `ExperimentOptions`."""

    @functools.wraps(command)
    def with_options(**kwargs: Any) -> Any:
        options = ExperimentOptions(**{name: kwargs.pop(name) for name in _SHARED})
        return command(options, **kwargs)

    decorators = [
        click.argument(
            "experiment_file",
            required=False,
            type=click.Path(exists=True, dir_okay=False, path_type=Path),
        ),
        wiring_option("the experiment's wiring, else rabbit's"),
        click.option(
            "--bus",
            type=click.Choice(list(get_args(BusKind))),
            help="CAN transport [default: the experiment's, else virtual: in one process, no "
            "root; shm: two processes in shared memory, lock-step's fastest].",
        ),
        click.option(
            "--channel",
            "channels",
            multiple=True,
            metavar="BUS=CHANNEL",
            help="Map a wiring bus to an interface channel, e.g. can0=vcan0 (repeatable).",
        ),
        click.option(
            "--udp-port",
            type=click.IntRange(1024, 65000),
            help="udp_multicast: the first bus's port, the i-th bus's is this + i [default: a "
            "free port per run].",
        ),
        click.option(
            "--mode", type=click.Choice(["lockstep", "realtime"]), help="[default: lockstep]"
        ),
        duration_option,
        click.option(
            "--startup-timeout",
            "startup_timeout_s",
            type=float,
            help="How long a node waits for its peer's first frames, s [default: the "
            "experiment's startup_timeout_s, 60].",
        ),
        click.option(
            "--rt-priority",
            type=click.IntRange(1, 99),
            help="Real time: run each node's loop SCHED_FIFO at this priority (root or "
            "CAP_SYS_NICE) [default: the experiment's scheduling.priority, else SCHED_OTHER].",
        ),
        click.option(
            "--cpu",
            "cpus",
            multiple=True,
            metavar="NODE=CPU",
            help="Real time: pin a node's loop to a CPU, e.g. controller=1 rig=0 (repeatable).",
        ),
        click.option(
            "--lock-memory",
            is_flag=True,
            help="Real time: mlockall each node's process, so no page fault lands on a tick.",
        ),
    ]
    wrapped: Any = with_options
    for decorator in reversed(decorators):
        wrapped = decorator(wrapped)
    return wrapped  # type: ignore[no-any-return]


SHIPPED_ROBOTS = tuple(
    sorted(
        folder.name
        for folder in configs.path("robots").iterdir()
        if (folder / "wiring.yaml").exists()
    )
)
"""The robots in the configs package (`configs/robots/<name>/wiring.yaml`)."""


def wiring_option(default: str) -> Callable[[F], F]:
    """--wiring FILE or --robot NAME (a shipped robot's wiring), the same options in every
    command that loads a robot's wiring; the command gets one `wiring` path (None: neither)."""

    def decorate(command: F) -> F:
        @functools.wraps(command)
        def with_wiring(*args: Any, robot: str | None, **kwargs: Any) -> Any:
            if robot is not None:
                if kwargs["wiring"] is not None:
                    raise click.UsageError("--robot and --wiring both name a wiring: give one")
                kwargs["wiring"] = configs.path(f"robots/{robot}/wiring.yaml")
            return command(*args, **kwargs)

        wrapped: Any = click.option(
            "--robot",
            type=click.Choice(SHIPPED_ROBOTS),
            help="A shipped robot: its wiring, robots/NAME/wiring.yaml in the installed configs "
            "package (the same as --wiring with that file).",
        )(with_wiring)
        wrapped = click.option(
            "--wiring",
            "wiring",
            type=click.Path(exists=True, dir_okay=False, path_type=Path),
            help=f"The robot's wiring file [default: {default}, robots/rabbit/wiring.yaml in the "
            "installed configs package].",
        )(wrapped)
        return wrapped  # type: ignore[no-any-return]

    return decorate


STDOUT = Path("-")


def json_option(contents: str) -> Callable[[F], F]:
    """--json FILE, the same option in every command with a summary; `contents`: what the
    document holds, for the help."""
    return click.option(
        "--json",
        "json_path",
        metavar="FILE",
        type=click.Path(dir_okay=False, allow_dash=True, path_type=Path),
        help=f"Also write the summary as one JSON document to FILE ({contents}); - writes it to "
        "stdout, which then holds the document alone.",
    )


class JsonSummary:
    """Where a command's output goes with `--json FILE`: the document to FILE (written whole,
    `hil.files`), or for `-` to stdout, alone there: the text summary is left out and the
    `wrote FILE` lines go to stderr. The file is checked writable at once, before the run."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.to_stdout = path == STDOUT
        if path is not None and not self.to_stdout:
            check_writable(path, "--json")

    def text(self, text: str) -> None:
        """A piece of the text summary: on stdout, unless the document goes there."""
        if not self.to_stdout:
            click.echo(text)

    def wrote(self, path: Path | str) -> None:
        click.echo(f"wrote {path}", err=self.to_stdout)

    def write(self, document: Mapping[str, Any]) -> None:
        """The document, if --json was given."""
        if self.path is None:
            return
        if self.to_stdout:
            click.echo(json.dumps(document, indent=2))
        else:
            write_json_atomically(self.path, dict(document))
            self.wrote(self.path)


def load_with_options(
    experiment_file: Path | None,
    wiring: Path | None,
    bus: str | None,
    channels: tuple[str, ...],
    udp_port: int | None,
    mode: str | None,
    startup_timeout_s: float | None,
    walk: Mapping[str, object],
    what: str,
    rig: Mapping[str, object] | None = None,
    scheduling: Mapping[str, object] | None = None,
) -> Experiment:
    """The experiment file (or the default experiment) with the options given on top; `walk`,
    `rig` and `scheduling`: that section's keys (None: not given). `what` names the command in
    errors."""
    experiment = load_experiment(experiment_file) if experiment_file else Experiment()
    bus_config = experiment.bus
    if bus is not None and bus != bus_config.kind:
        if bus_config.channels or bus_config.udp_port is not None:
            raise click.BadParameter(
                f"the experiment's bus is {bus_config.kind} with channels "
                f"{bus_config.channels or {}} (udp_port {bus_config.udp_port}); --bus {bus} would "
                "drop them: give --channel BUS=CHANNEL for it, or change the experiment file"
            )
        bus_config = BusConfig(kind=bus)
    if channels:
        mapping = dict(bus_config.channels)
        for item in channels:
            name, sep, channel = item.partition("=")
            if not sep or not name or not channel:
                raise click.BadParameter(f"{item!r}: expected BUS=CHANNEL, e.g. can0=vcan0")
            mapping[name] = channel
        bus_config = bus_config.model_copy(update={"channels": mapping})
    data = experiment.model_dump(exclude_unset=True)  # so a new wiring's walk defaults apply
    if wiring is not None:
        data["wiring"] = wiring
    data["bus"] = bus_config.model_dump()
    if udp_port is not None:
        data["bus"]["udp_port"] = udp_port
    data.setdefault("walk", {}).update({k: v for k, v in walk.items() if v is not None})
    data.setdefault("rig", {}).update({k: v for k, v in (rig or {}).items() if v is not None})
    for key, value in (scheduling or {}).items():
        if isinstance(value, dict):
            data.setdefault("scheduling", {}).setdefault(key, {}).update(value)
        elif value is not None:
            data.setdefault("scheduling", {})[key] = value
    if mode is not None:
        data["mode"] = mode
    if startup_timeout_s is not None:
        data["startup_timeout_s"] = startup_timeout_s
    return validate(Experiment, with_walk_defaults(data), what)


def scheduling_keys(
    rt_priority: int | None, cpus: tuple[str, ...], lock_memory: bool
) -> dict[str, object]:
    """--rt-priority, --cpu NODE=CPU and --lock-memory as `scheduling:` keys (None: not given)."""
    pinned: dict[str, int] = {}
    for item in cpus:
        node, sep, cpu = item.partition("=")
        if not sep or node not in ("controller", "rig") or not cpu.isdigit():
            raise click.BadParameter(
                f"--cpu {item!r}: expected NODE=CPU with NODE controller or rig, e.g. controller=1"
            )
        pinned[node] = int(cpu)
    return {"priority": rt_priority, "cpus": pinned, "lock_memory": lock_memory or None}
