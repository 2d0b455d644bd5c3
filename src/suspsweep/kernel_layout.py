"""Layout of the arrays the numba kernels write: metric row indices, status codes, record channels.

Plain constants, importable without numba (the CLI and the orchestration read results through
them before any kernel is needed).
"""
from __future__ import annotations

# indices into the metrics row written by the kernel
M_ACC_MS, M_ISO_MS, M_ACC_MAX, M_FDYN_MS, M_FDYN_MIN, M_ZCW_MS, M_ZCW_MIN, M_ZCW_MAX, \
    M_PPLUS_SUM, M_FA_MS, M_FA_MAX, M_STATUS, M_SAMPLES, \
    M_ZC_MS, M_VC_MS, M_ZW_MS, M_VW_MS, M_VCW_MS = range(18)
N_METRICS = 18
#: columns per batch a metrics row may carry after its N_METRICS (batch-means errors): the running
#: sums of the 10 mean squares, in the order M_ACC_MS, M_ISO_MS, M_FDYN_MS, M_ZCW_MS, M_FA_MS,
#: M_ZC_MS, M_VC_MS, M_ZW_MS, M_VW_MS, M_VCW_MS, copied at the end of each batch
N_BATCH_SUMS = 10
STATUS_OK, STATUS_UNSTABLE, STATUS_DIVERGED = 0, 1, 2
STATUS_NAMES = ("ok", "unstable", "diverged")

# time-series channels written when a record array is given
REC_CHANNELS = ("t", "zc_acc", "zc_iso", "fdyn", "zcw", "vcw", "fcw", "p_act", "zc", "vc", "zw", "vw", "zg")
DIVERGED_BOUND = 1.0e3  # [m], [m/s]: no quarter car state reaches this and stays physical
