"""The hull coefficient file: its format, reading, writing and check against a boat.

``rowsim hull`` (orchestrator/hull_bem.py, Capytaine) computes a hull's
radiation added mass and damping, hydrostatic stiffness and wetted areas
once and writes them to a JSON data file beside the boat file
(``STEM.hydro.json``, named by the boat file's ``hydrodynamics.coefficients``).
This module is that file's format and nothing else: it needs only numpy and
the standard library, so the FMUs, which carry ``rowsim.components``, read the
file with the same code as the engines.

The file (format FORMAT) holds, besides the coefficients, the hull parameters
they were computed for (``hull_parameters``, the RECORD_KEYS as {dotted key:
value}; hull geometry in m and kg, water density in kg/m^3, gravity in m/s^2)
and a sha256 of that record (``hull_parameters_sha256``). A simulation refuses
a file whose record no longer matches its boat file (``check``), never uses it
silently. Coefficient arrays: ``frequencies`` (rad/s, ascending),
``added_mass`` (kg, kg m, kg m^2) and ``radiation_damping`` (kg/s, kg m/s,
kg m^2/s), each (n, 6, 6) over the dofs DOFS, boat axes, about the hull's
centre of gravity G (docs/hull-hydrodynamics.md).

Problems raise ValueError with the whole message, as the other components do
(the orchestrator turns it into a ScenarioError naming the boat file and key).
"""
from __future__ import annotations

import hashlib
import json
import os

import numpy as np

FORMAT = "rowsim-hull-coefficients/1"
SUFFIX = ".hydro.json"
DOFS = ["surge", "sway", "heave", "roll", "pitch", "yaw"]
# the hull geometry and water keys the coefficients depend on
RECORD_KEYS = ("hull.length", "hull.design_displacement", "hull.fullness", "hull.centre_z",
               "hull.midship_x", "hull.freeboard", "water.density", "water.gravity")
# recorded when the boat file has them: elliptic sections of a shell's beam and
# draft, whose fullness follows from the strips (hull.stations)
OPTIONAL_RECORD_KEYS = ("hull.beam", "hull.draft", "hull.stations")
RTOL = 1e-9                                       # matching tolerance of recorded parameters


def hull_record(sc):
    """The hull parameters the coefficients depend on, as {dotted key: value}."""
    out = {}
    elliptic = "beam" in sc["hull"]
    for k in RECORD_KEYS + (OPTIONAL_RECORD_KEYS if elliptic else ()):
        table, key = k.split(".")
        if key in sc[table]:
            out[k] = float(sc[table][key])
    return out


def record_hash(record):
    """sha256 (hex) of a hull record, keys sorted."""
    text = json.dumps({k: record[k] for k in sorted(record)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def default_path(boat_file):
    """STEM.hydro.json beside the boat file STEM.toml."""
    stem = os.path.splitext(os.path.basename(boat_file))[0]
    return os.path.join(os.path.dirname(os.path.abspath(boat_file)), stem + SUFFIX)


def boat_file_of(data, path):
    """The boat file a data file was generated from (it lies beside it)."""
    name = data.get("boat_file") if isinstance(data, dict) else None
    return os.path.join(os.path.dirname(path), name) if name else path


def regenerate_hint(boat_file):
    return f"regenerate it with `rowsim hull {boat_file}`"


MAX_BYTES = 50_000_000        # a coefficient file is about 100 kB; a larger one is not one


def read(path, boat_file):
    """The parsed data file at ``path``, its coefficient arrays checked
    (``check_arrays``); a missing, unreadable, foreign or malformed one raises
    ValueError (the message tells how to regenerate it from ``boat_file``)."""
    if os.path.exists(path) and not os.path.isfile(path):
        raise ValueError(f"{path} is not a file; " + regenerate_hint(boat_file))
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_BYTES + 1)
    except FileNotFoundError:
        raise ValueError(f"no coefficient file {path}; " + regenerate_hint(boat_file)) from None
    except (OSError, ValueError) as exc:          # ValueError: a NUL byte in the name
        raise ValueError(f"cannot read coefficient file {path} ({exc}); "
                         + regenerate_hint(boat_file)) from None
    if len(raw) > MAX_BYTES:
        raise ValueError(f"{path} is larger than {MAX_BYTES // 1_000_000} MB, so not a coefficient "
                         "file; " + regenerate_hint(boat_file))
    try:
        data = json.loads(raw.decode("utf-8"))
    except RecursionError:
        raise ValueError(f"cannot read coefficient file {path} (nested too deep to be one); "
                         + regenerate_hint(boat_file)) from None
    except ValueError as exc:                     # not UTF-8, not JSON
        raise ValueError(f"cannot read coefficient file {path} ({exc}); "
                         + regenerate_hint(boat_file)) from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path} is not a {FORMAT} file; " + regenerate_hint(boat_file))
    check_arrays(data, path, boat_file)
    return data


def check_arrays(data, path, boat_file):
    """ValueError naming the key unless the file's arrays are what the engines
    read: ``frequencies`` (n >= 2, positive, ascending) and ``cadences`` (n,
    positive), ``added_mass`` and ``radiation_damping`` (n, 6, 6), all finite,
    and ``boat_file`` a name."""
    def bad(key, what):
        return ValueError(f"{os.path.basename(path)}: {key}: {what}; " + regenerate_hint(boat_file))

    if "boat_file" in data and not (isinstance(data["boat_file"], str) and data["boat_file"]):
        raise bad("boat_file", "expected the boat file's name")
    arrays = {}
    for key, shape in (("frequencies", (None,)), ("cadences", (None,)),
                       ("added_mass", (None, 6, 6)), ("radiation_damping", (None, 6, 6))):
        if key not in data:
            raise bad(key, "missing key")
        try:
            a = np.asarray(data[key], dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise bad(key, "expected an array of numbers") from None
        if a.ndim != len(shape) or any(want is not None and n != want for n, want in zip(a.shape, shape)):
            raise bad(key, f"expected an array of shape ({', '.join('n' if w is None else str(w) for w in shape)}), "
                           f"got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise bad(key, "every value must be finite")
        arrays[key] = a
    n = len(arrays["frequencies"])
    if n < 2 or any(len(arrays[k]) != n for k in arrays):
        raise bad("frequencies", f"at least two frequencies, and as many cadences and 6 x 6 matrices "
                                 f"({', '.join(f'{k} {len(v)}' for k, v in arrays.items())})")
    if not (np.all(arrays["frequencies"] > 0.0) and np.all(np.diff(arrays["frequencies"]) > 0.0)):
        raise bad("frequencies", "must be positive and ascending")
    if not np.all(arrays["cadences"] > 0.0):
        raise bad("cadences", "must be positive")
    for key in ("added_mass", "radiation_damping"):
        # the radiation added mass and damping matrices are positive semi-definite
        # (the energy the hull's motion gives the waves is not negative): no
        # diagonal entry of either is below zero
        diagonal = np.diagonal(arrays[key], axis1=1, axis2=2)
        if np.any(diagonal < 0.0):
            k, i = np.argwhere(diagonal < 0.0)[0]
            raise bad(key, f"a diagonal entry below zero ({DOFS[i]} at frequency {k}: {diagonal[k, i]:.4g}); "
                           "an added mass or damping matrix is positive semi-definite")


def mismatches(data, sc):
    """How the file's recorded hull parameters differ from scenario ``sc``'s (empty: none)."""
    want = hull_record(sc)
    have = data.get("hull_parameters", {})
    diff = []
    for k, v in want.items():
        h = have.get(k)
        if not isinstance(h, (int, float)) or not np.isclose(h, v, rtol=RTOL, atol=0.0):
            diff.append(f"{k} {h} in the file, {v} in the scenario")
    if not diff and data.get("hull_parameters_sha256") != record_hash(
            {k: float(have[k]) for k in want}):
        diff.append("its hull_parameters_sha256 does not match its hull_parameters")
    return diff


def check(data, sc, path, boat_file):
    """``data``, if it was computed for ``sc``'s hull; ValueError otherwise."""
    diff = mismatches(data, sc)
    if diff:
        raise ValueError(f"{os.path.basename(path)} was computed for other hull parameters ("
                         + "; ".join(diff) + "); " + regenerate_hint(boat_file)
                         + " or remove hydrodynamics.coefficients to use the strip estimates")
    return data


def arrays(data):
    """(frequencies (n,) rad/s, added mass (n, 6, 6), damping (n, 6, 6)) of a data file."""
    return (np.asarray(data["frequencies"], dtype=float),
            np.asarray(data["added_mass"], dtype=float),
            np.asarray(data["radiation_damping"], dtype=float))


def stamp(sc):
    """The record fields a data file for ``sc``'s hull carries: hull_parameters and its sha256."""
    record = hull_record(sc)
    return {"hull_parameters": record, "hull_parameters_sha256": record_hash(record)}


def write(data, path):
    """Write ``data`` to ``path`` atomically (a temporary file renamed over it).

    ``data`` must be a FORMAT file whose sha256 matches its hull record (``stamp``)."""
    if data.get("format") != FORMAT or data.get("hull_parameters_sha256") != record_hash(
            data.get("hull_parameters", {})):
        raise ValueError(f"not a {FORMAT} file with a hull record matching its sha256")
    tmp = path + ".tmp"
    try:
        with open(tmp, "w") as fh:
            json.dump(data, fh, indent=1)
            fh.write("\n")
        os.replace(tmp, path)
    except BaseException:
        if os.path.isfile(tmp):
            os.remove(tmp)            # nothing half-written is left beside the file
        raise
