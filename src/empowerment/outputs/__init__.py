"""Writing results so they are never lost, never half-written and never silently overwritten.

- every file is written to a temporary name in its target folder (prefix `TMP_PREFIX`) and
  moved into place with `os.replace` (atomic on one file system), so a crash leaves the old
  file or none, never half; the temporary is removed on any error (KeyboardInterrupt too), and
  temporaries a killed run left behind are removed by the next run that locks the folder
  (`atomic`);
- an `OSError` while writing (disk full, read-only file system, no permission) becomes one
  `OutputWriteError` naming the file and the reason (`atomic`);
- `output_lock` keeps two runs from writing into one folder at the same time (`lock`);
- `check_targets` refuses existing targets unless `force=True`; `begin_outputs` records in
  the folder which run is writing it, so a rerun of the same run (same `key`) completes the
  outputs an interrupted one left, without `force`; each output set has its own manifest
  (`manifest_name`), so a command never reads or removes another's record (`targets`);
- `run_key` / `command_key` name a run by its settings and, by content, its inputs: the
  library version, input files, a user model's source, a black box's `fingerprint()` (`keys`);
- `cf_global_attributes`, `flat_attributes` and `write_netcdf`: CF netCDF files (`netcdf`);
- `save_partial` / `load_partial` keep the finished chunks of a long computation so an
  interrupted run resumes from them; a resume file that is not exactly what this run would
  have written (other settings, other inputs, corrupted) is ignored with a note (`resume`).

netCDF is written by xarray's scipy engine (no netCDF4 library needed); install the `plots` extra.
"""

from ._common import note_stderr, require
from .atomic import (
    TMP_PREFIX,
    OutputWriteError,
    atomic_write,
    is_temporary,
    remove_stale_temporaries,
    save_figure,
    write_json,
    write_npz,
    write_text,
)
from .keys import command_key, content_fingerprint, file_sha256, run_key, tree_sha256
from .lock import LOCK, OutputLockedError, output_lock
from .netcdf import REFERENCE, cf_global_attributes, flat_attributes, write_netcdf
from .resume import load_partial, save_partial
from .targets import (
    MANIFEST,
    OutputExistsError,
    OutputSet,
    begin_outputs,
    check_targets,
    ensure_folder,
    manifest_name,
)

__all__ = [
    "LOCK", "MANIFEST", "REFERENCE", "TMP_PREFIX", "OutputExistsError", "OutputLockedError", "OutputSet",
    "OutputWriteError", "atomic_write", "begin_outputs", "cf_global_attributes", "check_targets", "command_key",
    "content_fingerprint", "ensure_folder", "file_sha256", "flat_attributes", "is_temporary", "load_partial",
    "manifest_name", "note_stderr", "output_lock", "remove_stale_temporaries", "require", "run_key", "save_figure",
    "save_partial", "tree_sha256", "write_json", "write_netcdf", "write_npz", "write_text",
]
