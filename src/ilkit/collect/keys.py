"""Key tables: which key does what while recording, for one env and device, without collisions.

Keys are X keysym names as ``xdotool key`` spells them (``Right``, ``space``, ``Escape``, ``n``), so a
script or a test can drive the recorder from the table ``ilkit record ENV --device D --keys --json``
prints. Episode keys follow LeRobot's recorder and diffusion_policy's PushT collector::

    save      Right or n       save the episode and go on (in the reset phase: start recording now)
    discard   Left or r        drop the episode and redo it (same seed)
    stop      Escape or q      stop; the episode in progress is not saved
    pause     space (held)     while held nothing steps (``p`` where Space takes over, in HG-DAgger)
    success   Return           mark the episode a success
    failure   BackSpace        mark it a failure

An env's steering keys come first: where a device steers with a key, the episode action drops that
alternative (fork steers with the arrows, so its save key is ``n``, not ``Right``). An action left with
no free key is an error naming both.
"""

from __future__ import annotations

from dataclasses import dataclass

from ilkit.errors import IlkitError

EPISODE_KEYS: dict[str, tuple[str, ...]] = {
    "save": ("Right", "n"),
    "discard": ("Left", "r"),
    "stop": ("Escape", "q"),
    "pause": ("space", "p"),
    "success": ("Return",),
    "failure": ("BackSpace",),
}
INTERVENE_KEYS = {"keyboard": "space", "mouse": "button1", "gamepad": "pad:RB"}
"""The take-over control of each device in HG-DAgger (hold, or press to toggle): a key, a mouse button, a pad button."""

ALIASES = {"equal": "plus", "KP_Add": "plus", "KP_Subtract": "minus"}
"""Keysyms that mean another: on most layouts ``+`` is Shift and ``=``, which arrives as ``equal``."""


@dataclass(frozen=True)
class KeyTable:
    """The keys of one recording context: episode actions (each with its bound alternatives) and the device's controls."""

    episode: dict[str, tuple[str, ...]]
    controls: dict[str, str]
    """Control name -> key, e.g. ``{"steer_left": "Left", "gain_up": "plus"}`` (keyboard only)."""
    intervene: str | None = None

    def action(self, key: str) -> str | None:
        """The episode action key ``key`` triggers (None: none)."""
        key = ALIASES.get(key, key)
        for name, keys in self.episode.items():
            if key in keys:
                return name
        return None

    def to_json(self) -> dict[str, str | None]:
        """One key per name: episode actions (their first bound key), ``intervene``, then the controls."""
        out: dict[str, str | None] = {name: keys[0] for name, keys in self.episode.items()}
        out["intervene"] = self.intervene
        return {**out, **self.controls}

    def rows(self) -> list[tuple[str, str]]:
        """(name, ``key[ or key]``) pairs: episode actions, the take-over control, then the device's controls."""
        rows = [(name, " or ".join(keys) + (" (hold)" if name == "pause" else "")) for name, keys in self.episode.items()]
        if self.intervene is not None:
            rows.append(("intervene", f"{self.intervene} (take over)"))
        return rows + list(self.controls.items())

    def lines(self) -> list[str]:
        """The table as text, one ``name  key[ or key]`` per line."""
        rows = self.rows()
        width = max(len(n) for n, _ in rows)
        return [f"{n:<{width}}  {k}" for n, k in rows]


def key_table(controls: dict[str, str], device: str, *, gated: bool = False) -> KeyTable:
    """The key table for a device whose controls are ``controls`` (keysyms it steers with).

    ``gated``: the HG-DAgger context, where ``INTERVENE_KEYS[device]`` takes over, so pause moves off
    Space. Raises IlkitError when an episode action is left with no key."""
    taken = set(controls.values())
    intervene = INTERVENE_KEYS.get(device) if gated else None
    if intervene is not None:
        taken.add(intervene)
    episode: dict[str, tuple[str, ...]] = {}
    for name, keys in EPISODE_KEYS.items():
        free = tuple(k for k in keys if k not in taken)
        if not free:
            raise IlkitError(f"key table: every key for {name!r} ({', '.join(keys)}) steers on device {device!r}")
        if name == "pause":
            free = free[:1]  # one pause key: Space, or p where Space is taken
        episode[name] = free
    dup = {k for keys in episode.values() for k in keys}
    assert len(dup) == sum(len(v) for v in episode.values()), "episode keys must be distinct"
    return KeyTable(episode=episode, controls=dict(controls), intervene=intervene)
