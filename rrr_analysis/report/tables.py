"""Formatted tables for the report: numbers in words, units and a few significant digits.

The rows of the workspace and SMC tables are described as data, one entry per quantity:
``(key path, label, unit, format)``.  A key path is a dotted path into the summary dict
(``"margins.phase_margin_deg"``); an entry whose key is missing is skipped, so a renamed or
new key never breaks the report.  Keys of the summary that no entry names still appear, in a
last group, with a label made from the key and a unit read from its suffix (``_dB``, ``_s``).
An entry with key ``None`` is a group heading; it is dropped when none of its rows exist.

To rename a key or add a quantity, edit :data:`WORKSPACE_ROWS` or :data:`SMC_ROWS` only.
"""

from __future__ import annotations

import json
import math
import re

__all__ = ["WORKSPACE_ROWS", "SMC_ROWS", "TRACKING_COLUMNS", "DASH", "sig", "format_value",
           "SMC_SKIP", "table_rows", "tracking_rows", "words", "json_text", "commit_text"]

#: shown for a value that does not exist (a missing metric, an undefined margin)
DASH = "\u2013"

#: the trajectory check (``TrajectoryCheck.to_dict()``)
WORKSPACE_ROWS = (
    ("ok", "Trajectory inside the workspace and clear of singularities", "", "yesno"),
    ("inside_workspace", "Inside the workspace at every sample", "", "yesno"),
    ("crosses_singularity", "Crosses or touches a singularity", "", "yesno"),
    ("first_outside_time_s", "First sample outside the workspace", "s", "time_none"),
    ("first_singular_time_s", "First singular sample", "s", "time_none"),
    ("samples", "Samples checked", "", "int"),
    ("mode", "Working mode", "", "mode"),
    ("min_distance_m", "Smallest distance to a singular pose", "mm", "mm"),
    ("min_distance_time_s", "\u2026 reached at", "s", "sig"),
    ("min_distance_type_I_m", "Smallest distance to the type I locus (det B = 0)", "mm", "mm"),
    ("min_distance_type_II_m", "Smallest distance to the type II locus (det A = 0)", "mm",
     "mm"),
    ("min_abs_det_A_normalized", "Smallest |det A|, normalized", "", "sig"),
    ("min_abs_det_B_normalized", "Smallest |det B|, normalized", "", "sig"),
    ("max_condition_number", "Largest condition number of the Jacobian", "", "sig"),
    ("tolerance", "A sample is singular below |det| of", "", "sig"),
)

#: the SMC loop analysis (``build._smc_summary``); old and new key names may both be listed
SMC_ROWS = (
    (None, "Closed-loop poles", None, None),
    ("design_poles_per_s", "Design poles \u2212C, \u2212K", "1/s", "poles"),
    ("continuous_poles_per_s", "Continuous loop", "1/s", "poles"),
    ("sampled_poles_s_equivalent_per_s", "Sampled loop, s = ln z / dt", "1/s", "poles"),
    ("sampled_design_deviation", "Sampled slow poles off the design by", "%", "percent"),
    ("design_lost_beyond_dt_s", "Design lost (poles off by > 10 %) beyond dt (bisected)", "s",
     "sig4_none"),
    (None, "Stability margins, loop broken at the plant input", None, None),
    ("margins.gain_margin", "Gain margin (linear)", "", "sig4"),
    ("margins.gain_margin_dB", "Gain margin", "dB", "sig"),
    ("margins.phase_margin_deg", "Phase margin", "deg", "sig"),
    ("margins.stability_margin", "Stability margin, min |1 + L|", "", "sig"),
    ("margins.stability_margin_frequency_rad_s", "\u2026 at", "rad/s", "sig"),
    ("margins.gain_crossover_rad_s", "Gain crossover frequency", "rad/s", "sig"),
    ("margins.phase_crossover_rad_s", "Phase crossover frequency", "rad/s", "sig"),
    ("margins.disk_margin", "Disk margin", "", "sig"),
    ("margins.disk_gain_margin_dB", "Disk gain margin", "dB", "sig"),
    ("margins.disk_gain_interval", "Gains the disk margin guarantees (linear)", "", "range"),
    ("margins.disk_phase_margin_deg", "Disk phase margin", "deg", "sig"),
    (None, "Reference step, continuous loop", None, None),
    ("step_info.rise_time_s", "Rise time", "s", "sig"),
    ("step_info.settling_time_s", "Settling time", "s", "sig"),
    ("step_info.overshoot_percent", "Overshoot", "%", "sig"),
    ("step_info.steady_state_value_rad", "Steady-state value (unit step)", "rad", "sig4"),
    (None, "Reference step, sampled loop", None, None),
    ("step_info_sampled.rise_time_s", "Rise time", "s", "sig"),
    ("step_info_sampled.settling_time_s", "Settling time", "s", "sig"),
    ("step_info_sampled.overshoot_percent", "Overshoot", "%", "sig"),
    ("step_info_sampled.steady_state_value_rad", "Steady-state value (unit step)", "rad",
     "sig4"),
    (None, "Model mismatch: true / nominal value for which the sampled loop is stable "
           "(bisected; \u2013 where the sweep holds no limit)", None, None),
    ("sampled_stable_ranges.J", "Inertia J: stable range", "", "range4"),
    ("sampled_stable_ranges.Kt", "Torque constant Kt: stable range", "", "range4"),
    ("sampled_stable_ranges.Ra", "Armature resistance Ra: stable range", "", "range4"),
    ("sampled_stable_ranges.Kb", "Back-EMF constant Kb: stable range", "", "range4"),
    ("sampled_stable_limits.J", "Inertia J: limits", "", "limits"),
    ("sampled_stable_limits.Kt", "Torque constant Kt: limits", "", "limits"),
    ("sampled_stable_limits.Ra", "Armature resistance Ra: limits", "", "limits"),
    ("sampled_stable_limits.Kb", "Back-EMF constant Kb: limits", "", "limits"),
    ("continuous_stable_limits.J", "Continuous loop, J: limits", "", "limits"),
    ("continuous_stable_limits.Kt", "Continuous loop, Kt: limits", "", "limits"),
    ("continuous_stable_limits.Ra", "Continuous loop, Ra: limits", "", "limits"),
    ("continuous_stable_limits.Kb", "Continuous loop, Kb: limits", "", "limits"),
    ("direct_drive.inertia_factor", "Direct drive: reflected inertia / J", "", "sig"),
    ("direct_drive.sampled_stable", "Direct drive: sampled loop stable", "", "yesno"),
    ("direct_drive.continuous_stable", "Direct drive: continuous loop stable", "", "yesno"),
    (None, "Coupling of the multibody plant", None, None),
    ("coupling_max_offdiagonal_10Hz", "Largest |G_ij| / |G_ii| at 10 Hz", "", "sig"),
)

#: columns of the SMC summary's ``tracking_vs_dt`` list: (key, header, unit, format)
TRACKING_COLUMNS = (
    ("dt_s", "sample time dt", "s", "sig"),
    ("rms_platform_error_mm", "RMS platform error", "mm", "sig"),
    ("final_platform_error_mm", "final platform error", "mm", "sig"),
    ("time_to_band_s", "in 1 mm band from", "s", "time_never"),
)

#: keys of the SMC summary shown in a table of their own (:func:`tracking_rows`)
SMC_SKIP = ("tracking_vs_dt",)

_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075"
                             "\u2076\u2077\u2078\u2079")

#: unit suffixes of key names (longest first), for keys no entry describes
_SUFFIX_UNITS = (("_per_s", "1/s"), ("_rad_s", "rad/s"), ("_dB", "dB"), ("_deg", "deg"),
                 ("_mm", "mm"), ("_rad", "rad"), ("_Hz", "Hz"), ("_V", "V"), ("_s", "s"),
                 ("_m", "m"))


def sig(x, digits=3) -> str:
    """``x`` with ``digits`` significant digits: fixed notation from 1e-3 to 1e5, else
    ``1.23×10⁻⁵``; integers in that range keep all their digits (1234, not 1.23e3)."""
    if x is None:
        return DASH
    if isinstance(x, bool):
        return "yes" if x else "no"
    x = float(x)
    if math.isnan(x):
        return DASH
    if math.isinf(x):
        return "\u221e" if x > 0 else "\u2212\u221e"
    if x == 0:
        return "0"
    r = float(f"{x:.{digits - 1}e}")  # round first: 0.99996 to 4 digits is 1.000
    mag = math.floor(math.log10(abs(r)))
    if -3 <= mag < 5:
        if mag >= digits - 1:  # the integer part has enough digits: keep them all
            return f"{round(x):d}"
        return f"{r:.{digits - 1 - mag}f}"
    mant, exp = f"{x:.{digits - 1}e}".split("e")
    return f"{mant}\u00d710{str(int(exp)).translate(_SUPERSCRIPT)}"


def _poles(rows) -> str:
    """[[re, im], ...] as real values and conjugate pairs a ± bj; None (z = 0) as -∞."""
    out, seen = [], set()
    for k, p in enumerate(rows):
        if k in seen:
            continue
        if p is None:
            out.append("\u2212\u221e")
            continue
        if isinstance(p, (int, float)):
            out.append(sig(p))
            continue
        re_, im = float(p[0]), float(p[1])
        if abs(im) <= 1e-12 * max(abs(re_), 1.0):
            out.append(sig(re_))
            continue
        mate = next((j for j in range(k + 1, len(rows)) if j not in seen and rows[j] is not None
                     and not isinstance(rows[j], (int, float))
                     and math.isclose(rows[j][0], re_) and math.isclose(rows[j][1], -im)), None)
        if mate is not None:
            seen.add(mate)
            out.append(f"{sig(re_)} \u00b1 {sig(abs(im))}j")
        else:
            out.append(f"{sig(re_)} {'+' if im > 0 else '-'} {sig(abs(im))}j")
    return ", ".join(out) if out else DASH


def format_value(value, how="sig") -> str:
    """One value as text; ``how`` is a format name of the row tables (see the module)."""
    if how == "time_none":
        return "none" if value is None else sig(value)
    if how == "time_never":
        return "never" if value is None else sig(value)
    if how == "sig_none":
        return "not within the sweep" if value is None else sig(value)
    if how == "sig4_none":
        return "not within the sweep" if value is None else sig(value, 4)
    if how == "limits":  # [lower, upper], either None where the sweep holds no limit
        if value is None:
            return DASH
        lo, hi = value
        parts = ([f"unstable below {sig(lo, 4)}"] if lo is not None else []) + \
                ([f"unstable above {sig(hi, 4)}"] if hi is not None else [])
        return ", ".join(parts) or "none within the sweep"
    if how == "range":
        return "nowhere" if value is None else f"{sig(value[0])} to {sig(value[1])}"
    if how == "range4":
        return "nowhere" if value is None else f"{sig(value[0], 4)} to {sig(value[1], 4)}"
    if value is None:
        return DASH
    if how == "yesno":
        return "yes" if value else "no"
    if how == "int":
        return f"{int(value):d}"
    if how == "sig4":
        return sig(value, 4)
    if how == "mm":
        return sig(value * 1e3)
    if how == "percent":
        return sig(value * 100)
    if how == "mode":
        return ", ".join(f"{int(v):+d}" for v in value)
    if how == "poles":
        return _poles(value)
    if how == "text":
        return str(value)
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        return sig(value)
    if isinstance(value, (list, tuple)):
        return ", ".join(format_value(v, how) for v in value) or DASH
    if isinstance(value, dict):
        return "; ".join(f"{words(k)} {format_value(v, how)}" for k, v in value.items())
    return str(value)


def _get(data, path):
    node = data
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(path)
        node = node[part]
    return node


def words(key) -> str:
    """A snake_case key as words without its unit suffix: ``min_distance_m`` -> ``min
    distance``."""
    key = str(key)
    for suffix, _ in _SUFFIX_UNITS:
        if key.endswith(suffix) and len(key) > len(suffix):
            key = key[: -len(suffix)]
            break
    text = re.sub(r"(?<=[a-z])(?=[A-Z][a-z])", " ", key).replace("_", " ").strip()
    return text[:1].upper() + text[1:]


def _unit_of(key) -> str:
    return next((u for suffix, u in _SUFFIX_UNITS if str(key).endswith(suffix)), "")


def _leaves(data, prefix=""):
    for k, v in data.items():
        path = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            yield from _leaves(v, f"{path}.")
        else:
            yield path, v


def table_rows(data, spec, other_heading="Other quantities", skip=()) -> list:
    """Rows ``{"label", "value", "unit", "heading"}`` of ``data`` described by ``spec``.

    Entries whose key is missing are skipped; leaves of ``data`` that no entry names (and
    that are not in ``skip``) follow under ``other_heading``.  A heading row has
    ``heading=True`` and empty value and unit.
    """
    rows, pending, named = [], None, set()
    for path, label, unit, how in spec:
        if path is None:
            pending = {"label": label, "value": "", "unit": "", "heading": True}
            continue
        named.add(path)
        try:
            value = _get(data, path)
        except KeyError:
            continue
        if pending is not None:
            rows.append(pending)
            pending = None
        try:
            text = format_value(value, how)
        except (TypeError, ValueError, KeyError, IndexError):  # a value of a new shape
            text = format_value(value)
        rows.append({"label": label, "value": text, "unit": unit or "", "heading": False})
    extra = [(p, v) for p, v in _leaves(data) if p not in named
             and p.split(".")[0] not in skip]
    if extra:
        rows.append({"label": other_heading, "value": "", "unit": "", "heading": True})
        for path, value in extra:
            *parents, last = path.split(".")
            label = ": ".join([words(p) for p in parents] + [words(last)])
            rows.append({"label": label, "value": format_value(value), "unit": _unit_of(last),
                         "heading": False})
    return rows


def tracking_rows(smc_summary) -> tuple:
    """Headers ``"name (unit)"`` and rows of text of the SMC summary's tracking-vs-dt list
    (empty when it is missing)."""
    runs = smc_summary.get("tracking_vs_dt") or []
    headers = [f"{h} ({u})" if u else h for _, h, u, _ in TRACKING_COLUMNS]
    rows = [[format_value(r.get(k), how) for k, _, _, how in TRACKING_COLUMNS] for r in runs]
    return headers, rows


def commit_text(meta) -> str:
    """The source commit for the reports: ``meta["git_commit"]``, and, when ``meta`` has
    ``build`` (``rrr_analysis._provenance.build_info()``), whether the tree was modified."""
    commit = meta.get("git_commit") or "unknown"
    if (meta.get("build") or {}).get("dirty"):
        commit += " (with uncommitted changes)"
    return commit


def json_text(obj) -> str:
    """JSON with one top-level entry per line (nested values compact): a page of text that
    reads as JSON and parses as JSON."""
    if not isinstance(obj, dict) or not obj:
        return json.dumps(obj, default=_plain)
    items = [f" {json.dumps(k)}: {json.dumps(v, default=_plain)}" for k, v in obj.items()]
    return "{\n" + ",\n".join(items) + "\n}"


def _plain(o):
    if hasattr(o, "tolist"):
        return o.tolist()
    if isinstance(o, tuple):
        return list(o)
    return str(o)

