"""
How robust is it
================

A controller is designed on a nominal motor; the motor it drives differs. A *study* runs one
scenario many times with the quantities it varies drawn from a design (random, Latin
hypercube, a grid, or Saltelli's for Sobol indices), for several laws, and summarizes the
runs. It runs serially, on a local Dask cluster (one process per core, the default), or on
a real cluster by address; the table of runs is the same in every case.

This page runs a small Monte-Carlo of motor mismatch on a local cluster of two workers. The
same study as TOML runs from the command line: ``rrr-sweep study.toml --out DIR``. Studies
need the ``study`` extra (Dask, pandas, pyarrow, SALib): ``pip install ".[study]"``.
"""

# %%
# Declaring a study
# -----------------
# The TOML form and the :class:`rrr_analysis.Study` object are the same thing; every key,
# distribution and law is checked before anything runs.

import matplotlib.pyplot as plt
from dask.distributed import Client, LocalCluster

import rrr_analysis as rrr

STUDY = """
[study]
name = "back-EMF and inertia mismatch"
case = "4"
laws = ["NONSYNC", "SYNC2", "SYNC-LQR"]
design = "lhs"
n = 60
seed = 1
metrics = ["rms_platform_error_mm", "rms_sync_error_rad", "max_voltage_V"]
[vary."mismatch.Kb"]
distribution = "uniform"
low = 0.96
high = 1.04
[vary."mismatch.J"]
distribution = "truncnormal"
mean = 1.0
std = 0.1
low = 0.7
high = 1.3
"""

study = rrr.Study.from_toml(STUDY)  # a file's path, or its text
print(f"{study.name}: {study.n_draws} draws x {len(study.laws)} laws")

# %%
# Running it on a local cluster
# -----------------------------
# ``client=`` takes any Dask client. Here a ``LocalCluster`` of two workers in this process
# (threads), so that this page runs as it is. By default (``run_study(study)``, or
# ``workers=N``, or ``rrr-sweep``) the toolkit starts one worker *process* per core, and
# ``scheduler="tcp://host:8786"`` uses a real cluster; a script that starts worker processes
# needs Python's usual ``if __name__ == "__main__":`` guard, since each worker re-imports
# it. Chunks of draws are the tasks; a chunk's runs go through the batch engine together.

with LocalCluster(n_workers=2, threads_per_worker=1, processes=False) as cluster, \
        Client(cluster) as client:
    result = rrr.run_study(study, client=client, progress=False)
runs = result.to_pandas()  # one row per (draw, law): the drawn factors, status, metrics
print(runs.groupby("law")["status"].value_counts().unstack(fill_value=0))

# %%
# The SMC's margin was tiny (a gain margin of 1.018, see the first tutorial page): a
# back-EMF constant a few per cent below nominal destabilizes NONSYNC's loop, and those
# runs diverge. The summary counts them per law.

for law, s in result.summary["laws"].items():
    ok = runs[(runs["law"] == law) & (runs["status"] == "ok")]
    print(f"{law:9s} success rate {s['success_rate']:.0%}; RMS platform error of the runs "
          f"that finished: median {ok['rms_platform_error_mm'].median():.2f} mm, "
          f"max {ok['rms_platform_error_mm'].max():.2f} mm")

# %%
# Where the failures are
# ----------------------
# Plotting each run against the two drawn factors shows the boundary.

# the sampled SMC loop's stability limit in Kb, by bisection (see the first page)
kb_limit = rrr.full_analysis(rrr.RobotParams.paper(), tracking=False)["mismatch"]["Kb"][
    "sampled_stable_limits"][0]
print(f"the sampled SMC loop is stable for Kb / Kb nominal > {kb_limit:.4f}")
fig, axes = plt.subplots(1, len(study.laws), figsize=(11, 3.5), sharey=True, layout="constrained")
for ax, law in zip(axes, study.laws, strict=True):
    rows = runs[runs["law"] == law]
    ok = (rows["status"] == "ok").to_numpy()
    ax.scatter(rows["mismatch.Kb"][ok], rows["mismatch.J"][ok], s=10, label="ran")
    ax.scatter(rows["mismatch.Kb"][~ok], rows["mismatch.J"][~ok], s=14, marker="x",
               color="C3", label="diverged")
    ax.axvline(kb_limit, color="k", lw=0.8, ls=":", label="sampled SMC's limit")
    ax.set(title=law, xlabel="Kb / Kb nominal [-]")
axes[0].set_ylabel("J / J nominal [-]")
fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=3)

# %%
# NONSYNC and SYNC2 fail to the left of the sampled SMC loop's stability limit (dotted),
# whatever J is: their loops are that SMC. SYNC-LQR, designed on the sampled model with
# integral action, holds everywhere in this range.

# %%
# The same table, serially
# ------------------------
# ``workers=0`` runs the study in this process, with no cluster: the table is bitwise the
# same (the draws are a function of the study alone, and every run is deterministic).

serial = rrr.run_study(study, workers=0, progress=False).to_pandas()
print("serial table equals the cluster's:", serial.equals(runs))

plt.show()  # when run as a script
