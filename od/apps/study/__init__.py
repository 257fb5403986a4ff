"""The skeleton every study of the toolkit follows: job -> stages -> report -> figures.

* :mod:`.schema` -- job files: one schema language (each key's type and physical range), one loader;
* :mod:`.folder` -- the study folder: atomic stage folders with a settings digest, task records;
* :mod:`.runner` -- the one task runner (in-process, local processes, Dask);
* :mod:`.progress` -- the one progress reporter;
* :mod:`.report` -- the one report writer;
* :mod:`.forces` -- the one force-model builder from job tables, and the satellites of a job;
* :mod:`.ephemeris_files` -- the ephemeris files the studies write and read (CSV, CCSDS OEM, Parquet);
* :mod:`.study` -- :class:`Study`, its stages, :func:`run_study` and the command line built from it.
"""
from .folder import Records, StudyFolder, settings_digest
from .progress import Progress
from .report import Report
from .runner import Runner, Task, TaskError, TaskFailure
from .schema import NUMBER, JobBase, JobError, Key, Table, checked_name, load_tables, number_list, read_toml
from .study import Option, StageContext, StageSpec, Study, run_command, run_study

__all__ = ["Study", "StageSpec", "StageContext", "Option", "run_study", "run_command", "StudyFolder", "Records",
           "settings_digest", "Runner", "Task", "TaskError", "TaskFailure", "Progress", "Report", "JobError", "JobBase",
           "Key", "Table", "NUMBER", "load_tables", "read_toml", "checked_name", "number_list"]
