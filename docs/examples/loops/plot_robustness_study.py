"""
A small robustness study
========================

A controller that works on the nominal motor may not survive a motor that differs from
its model by a few per cent.  An :class:`rrr_analysis.Study` runs one scenario many
times with some settings drawn from a design, for several laws, and
:func:`rrr_analysis.run_study` runs it serially, on a Dask ``LocalCluster`` or on a
cluster of machines, with bitwise the same table.  This example draws the true back-EMF
constant Kb of the paper's case 2 uniformly within +/- 4 % of the controller's nominal
value, 50 draws for NONSYNC and SYNC1 (100 runs on the decoupled plant, serially), and
reads the table with :meth:`~rrr_analysis.StudyResult.to_pandas`.
"""

# %%
# The study, declared in TOML
# ---------------------------
# The same text in a file runs from the command line as ``rrr-sweep STUDY.toml --out DIR``.
import matplotlib.pyplot as plt
import numpy as np

import rrr_analysis as rrr

study = rrr.Study.from_toml("""
[study]
name = "the SMC and the fuzzy PD under back-EMF mismatch"
case = "2"
laws = ["NONSYNC", "SYNC1"]
design = "random"
n = 50
seed = 0
metrics = ["rms_platform_error_mm", "rms_sync_error_rad"]
[vary."mismatch.Kb"]
distribution = "uniform"
low = 0.96
high = 1.04
""")
result = rrr.run_study(study, workers=0, progress=False)  # workers=2: a LocalCluster
table = result.to_pandas()
print(f"{len(table)} runs; columns: {list(table.columns)}")
print(table.groupby(["law", "status"]).size().unstack(fill_value=0))
for law in study.laws:
    s = result.summary["laws"][law]
    print(f"{law}: {100 * s['success_rate']:.0f} % of the draws held; median RMS platform "
          f"error {s['metrics']['rms_platform_error_mm']['median']:.2f} mm")

# %%
# Where the SMC breaks
# --------------------
# A diverged run is a row with its status, not an exception.  The NONSYNC draws that
# diverged and those that held bracket the stability limit in Kb.
smc = table[table.law == "NONSYNC"]
bad = smc[smc.status == "diverged"]["mismatch.Kb"]
good = smc[smc.status == "ok"]["mismatch.Kb"]
if len(bad):
    print(f"NONSYNC: diverged for true Kb up to {bad.max():.4f} x nominal, held from "
          f"{good[good > bad.max()].min():.4f} x on; every diverged draw below every held "
          f"one: {bool(bad.max() < good.min())}")
sync1 = table[table.law == "SYNC1"]
print(f"SYNC1: {int((sync1.status == 'ok').sum())} of {len(sync1)} draws held")

fig, ax = plt.subplots(figsize=(8, 4.2), constrained_layout=True)
for k, law in enumerate(study.laws):
    rows = table[table.law == law]
    ok = rows.status == "ok"
    ax.semilogy(rows["mismatch.Kb"][ok], rows["rms_platform_error_mm"][ok], "o",
                color=f"C{k}", label=f"{law}, held")
    if (~ok).any():
        top = np.full((~ok).sum(), 200.0)
        ax.semilogy(rows["mismatch.Kb"][~ok], top, "x", color=f"C{k}", ms=8,
                    label=f"{law}, diverged (drawn at 200 mm)")
ax.set(xlabel="true Kb / nominal Kb (-)", ylabel="RMS platform error (mm)",
       title="Case 2 under back-EMF mismatch: 100 runs")
ax.legend(fontsize=8)
plt.show()
