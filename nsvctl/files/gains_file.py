"""Gains files: a controller's tuned gains or weights as a small JSON file.

``nsvctl tune`` writes its best result as such a file (``best_gains.json``);
``nsvctl paper --gains FILE``, ``nsvctl compare --gains FILE`` and a campaign
file's ``gains = "FILE"`` read it back.  The file says which controller it
configures::

    {"format": "nsvctl-gains", "version": 3, "controller": "tsm", "law": "super_twisting",
     "name": "...", "gains": {"slow": {"observer": {"K": [20.0], ...}, ...}, "fast": {...}},
     "sha256": "..."}

    {"format": "nsvctl-gains", "version": 3, "controller": "lqr_aw", "name": "...",
     "weights": {"attitude_deg": 0.1, "rate_deg": 20.0, "integral_time": 0.1},
     "tracking_time": 0.03, "sha256": "..."}

A TSM file holds every gain of :class:`nsvctl.CascadeGains`
(:meth:`~nsvctl.CascadeGains.to_dict`), each with 1 value (every channel) or
3 (one per channel of the cascade's loops), and ``law``, the sliding-mode law
they were made for (:attr:`nsvctl.CascadeGains.law`: ``"tsm"``, ``"super_twisting"``,
or ``null``: any), which ``nsvctl paper``, ``nsvctl compare`` and campaigns fly; an LQR
file the
:class:`nsvctl.blocks.lqr_weights.BrysonWeights` and the anti-windup time constant
(``null`` for plain LQR), each one number or three (per axis, as
:class:`~nsvctl.blocks.lqr_weights.BrysonWeights` takes them).  ``sha256`` is the
:func:`nsvctl.files.integrity.document_hash` of the rest of the document: a file
whose content no longer matches it, or a version-2 or 3 file without it, is
refused as damaged (:class:`nsvctl.files.integrity.DamagedFile`).  Version 1 (the
same without ``sha256``, e.g. written by hand) is read; it cannot be verified, only
checked.  Versions 1 and 2 may leave out ``law`` (version 2 does not record it): a TSM
file without it is read as made for law ``"tsm"``, unless its super-twisting gains k₁, k₂ are not
their defaults: then it is refused, since it may be a super-twisting tuning
(add ``"law"``, and make it version 1 without ``sha256``).  The file is checked whole when it
is read: format, version, checksum, every key, type and value, the channel
counts; one-line errors that start with the path and name the key, the value
and the rule.  JSON nested deeper than Python's reader can follow is refused
the same way, and so are a key given twice in one object (whose hidden first value a
checksum of what was read cannot see) and an integer too long for Python to read, naming
the key (:func:`nsvctl.files.jsonio.read_json`).
"""

from dataclasses import replace
import os

from .integrity import DamagedFile, document_hash
from .jsonio import read_json, write_json
from ..vehicles.cascade import ATTITUDE
from ..blocks.lqr_weights import BrysonWeights, LQRBaseline
from ..blocks.params import CascadeGains, GAIN_SETS, LAWS, LawGains
from ..validate import check_choice, check_input_file, check_integer, check_keys, check_type

__all__ = [
    "GAINS_FORMAT",
    "GAINS_VERSION",
    "GAINS_CONTROLLERS",
    "CONTROLLER_NAMES",
    "display_name",
    "gains_document",
    "write_gains",
    "load_gains",
    "is_gains_file",
    "resolve_gains",
]

GAINS_FORMAT = "nsvctl-gains"
"""The ``format`` entry of every gains file."""
GAINS_VERSION = 3
"""The version written; :data:`GAINS_VERSIONS` are those read (1: without a checksum)."""
GAINS_VERSIONS = (1, 2, 3)
"""The versions of gains files read (1: without a checksum)."""
GAINS_CONTROLLERS = ("tsm", "lqr", "lqr_aw")
"""The controllers a gains file can configure."""
CONTROLLER_NAMES = {"tsm": "TSM", "lqr": "LQR", "lqr_aw": "LQR + anti-windup"}
"""The controllers' names in figures and legends, by id."""


def display_name(controller):
    """The name of a controller id in figures (:data:`CONTROLLER_NAMES`; other ids as they are).

    Parameters
    ----------
    controller : str
        A controller id (``"tsm"``, ``"lqr"``, ...).

    Returns
    -------
    str
    """
    return CONTROLLER_NAMES.get(controller, controller)


def gains_document(controller, name="custom"):
    """The JSON document of a controller's gains.

    Parameters
    ----------
    controller : CascadeGains or nsvctl.blocks.lqr_weights.LQRBaseline
    name : str
        Label stored in the file (the gains' name when read back).

    Returns
    -------
    dict
        The document of :data:`GAINS_VERSION`, with its ``sha256``.
    """
    head = {"format": GAINS_FORMAT, "version": GAINS_VERSION}
    if isinstance(controller, CascadeGains):
        body = {
            **head,
            "controller": "tsm",
            "law": controller.law,
            "name": name,
            "gains": controller.to_dict(),
        }
    elif isinstance(controller, LQRBaseline):
        w = controller.weights
        body = {
            **head,
            "controller": controller.controller,
            "name": name,
            "weights": {
                "attitude_deg": w.attitude_deg,
                "rate_deg": w.rate_deg,
                "integral_time": w.integral_time,
            },
            "tracking_time": controller.tracking_time,
        }
    else:
        raise ValueError(f"controller={controller!r}: must be a CascadeGains or an LQRBaseline")
    return {**body, "sha256": document_hash(body)}


def write_gains(path, controller, name="custom"):
    """Write :func:`gains_document` to ``path`` (standard JSON); returns ``path``.

    Parameters
    ----------
    path : str
        The file written.
    controller : CascadeGains or LQRBaseline
        The controller whose gains are written.
    name : str
        The name recorded in the file.

    Returns
    -------
    str
        ``path``.
    """
    return write_json(path, gains_document(controller, name))


def _verified(path, data):
    """The document without its checksum, after checking format, version and checksum."""
    check_type("gains file", data, dict, "a JSON object")
    if data.get("format") != GAINS_FORMAT:
        raise ValueError(
            f"format={data.get('format')!r}: must be {GAINS_FORMAT!r} (a file "
            "written by nsvctl tune or nsvctl.files.gains_file.write_gains)"
        )
    version = check_choice("version", check_integer("version", data.get("version")), GAINS_VERSIONS)
    body = {k: v for k, v in data.items() if k != "sha256"}
    if version >= 2:
        if "sha256" not in data:
            raise DamagedFile(path, f"no 'sha256' checksum (required in version {version})")
        if data["sha256"] != document_hash(body):
            raise DamagedFile(
                path,
                "its content differs from the 'sha256' checksum recorded "
                "when it was written (edited or corrupted; write it with "
                "nsvctl.files.gains_file.write_gains, or as version 1 without a checksum)",
            )
    elif "sha256" in data:
        raise ValueError("sha256: version 1 has no checksum (a checksummed file is version 2 or 3)")
    return body


def _from_document(data, default_name):
    kind = check_choice("controller", data.get("controller"), GAINS_CONTROLLERS)
    name = data.get("name", default_name)
    check_type("name", name, str, "a string")
    if kind == "tsm":
        check_keys("gains file", data, ("format", "version", "controller", "law", "name", "gains"))
        gains = CascadeGains.from_dict(data.get("gains"), name=name)
        try:
            gains.check_channels(len(ATTITUDE))
        except ValueError as exc:
            raise ValueError(f"gains.{exc}") from None
        return replace(gains, law=_law(data, gains))
    check_keys(
        "gains file", data, ("format", "version", "controller", "name", "weights", "tracking_time")
    )
    weights = data.get("weights")
    check_type("weights", weights, dict, "a table of Bryson sizes")
    check_keys("weights", weights, ("attitude_deg", "rate_deg", "integral_time"))
    for key, value in weights.items():
        check_type(f"weights.{key}", value, (int, float, list), "a number or three (per axis)")
    tracking_time = data.get("tracking_time")
    if kind == "lqr" and tracking_time is not None:
        raise ValueError(
            f"tracking_time={tracking_time!r}: must be null for controller 'lqr' (no anti-windup)"
        )
    if kind == "lqr_aw":
        check_type(
            "tracking_time",
            tracking_time,
            (int, float, list),
            "a number or three (per moment l, m, n)",
        )
    label = name.replace(".", "_") or kind
    return LQRBaseline(label, BrysonWeights(**weights), tracking_time)


def _law(data, gains):
    """The ``law`` of a TSM document (:data:`nsvctl.blocks.params.LAWS` or None)."""
    if "law" in data:
        law = data["law"]
        return law if law is None else check_choice("law", law, LAWS)
    if data["version"] >= 3:
        raise ValueError(
            f"law: missing (required in version {data['version']}: one of {LAWS} or null)"
        )
    default = LawGains()
    changed = [
        f"{loop}.law.{k}"
        for loop in ("slow", "fast")
        for k in ("k1", "k2")
        if getattr(getattr(gains, loop).law, k) != getattr(default, k)
    ]
    if changed:
        raise ValueError(
            f"law: not recorded (version {data['version']}), and "
            f"{', '.join(changed)} are not their defaults: the gains may be made "
            f"for law 'super_twisting'; add \"law\": one of {LAWS} (a hand-edited "
            "file is version 1, without sha256)"
        )
    return "tsm"


def load_gains(path):
    """Read a gains file: a :class:`~nsvctl.CascadeGains` (TSM) or an
    :class:`~nsvctl.blocks.lqr_weights.LQRBaseline` (LQR, LQR with anti-windup).

    Files written before the LQR sizes could be set per axis (one number each) load
    unchanged.

    Parameters
    ----------
    path : str or os.PathLike
        The gains file.

    Returns
    -------
    CascadeGains or LQRBaseline

    Raises
    ------
    ValueError
        Missing, unreadable or malformed file (not JSON, nested too deep, a key
        given twice in one object, an integer too long to read: naming the key),
        unknown format or version, or gains that are refused: one line that
        starts with the path.
    DamagedFile
        A `ValueError`: the checksum is missing (version 2) or does not match.
    """
    path = check_input_file("gains file", path)
    data = read_json(path, "gains file")
    stem = os.path.splitext(os.path.basename(path))[0]
    try:
        return _from_document(_verified(path, data), stem)
    except DamagedFile:
        raise
    except ValueError as exc:
        raise ValueError(f"{path}: {' '.join(str(exc).split())}") from None


def is_gains_file(value):
    """Whether a ``gains`` value names a file (ends in ``.json``) rather than a gain set.

    Parameters
    ----------
    value : object
        A ``gains`` value.

    Returns
    -------
    bool
    """
    return isinstance(value, str) and value.endswith(".json")


def resolve_gains(value, controller=None):
    """A gain-set name or a gains file, as what the simulations take.

    Parameters
    ----------
    value : str
        A key of :data:`nsvctl.GAIN_SETS` or the path of a gains file.
    controller : str, optional
        Refuse a file made for another controller (``"tsm"``, ``"lqr"``,
        ``"lqr_aw"``).

    Returns
    -------
    str, CascadeGains or LQRBaseline
        The name itself, or the file's content (:func:`load_gains`).
    """
    if not is_gains_file(value):
        return check_choice("gains", value, sorted(GAIN_SETS))
    loaded = load_gains(value)
    kind = "tsm" if isinstance(loaded, CascadeGains) else loaded.controller
    if controller is not None and kind != controller:
        raise ValueError(f"{value}: holds {kind} gains, the controller here is {controller!r}")
    return loaded
