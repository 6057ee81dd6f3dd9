"""Studies: the study-file schema, run expansion, executors, the result store, the report."""
from .runner import report_only, run_study
from .schema import Study, StudyError, read_study

__all__ = ["Study", "StudyError", "read_study", "run_study", "report_only"]
