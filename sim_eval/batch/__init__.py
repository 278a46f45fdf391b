"""Batch evaluation: many objects through :func:`sim_eval.batch.pipeline.run_object`, resumable.

One job per module: :mod:`.inputs` (files, folders, globs, scales, safe names), :mod:`.layout`
(file names), :mod:`.outlock` (one run per folder), :mod:`.store`
(the output layout, the resume key, results on disk), :mod:`.task` (the per-object task),
:mod:`.schedule` (one loop over the local and Ray backends), :mod:`.report` (summary files),
:mod:`.run` (``run_batch``, which ties them together).
"""
from sim_eval.batch.inputs import INPUT_SUFFIXES, MESH_SUFFIXES, BatchObject, collect_inputs, read_scales, safe_name
from sim_eval.batch.report import summary_markdown, summary_row, write_summary
from sim_eval.batch.run import BatchResult, run_batch
from sim_eval.batch.store import OBJECTS_DIR, complete_record, load_results, object_dir

__all__ = ["INPUT_SUFFIXES", "MESH_SUFFIXES", "OBJECTS_DIR", "BatchObject", "BatchResult",
           "collect_inputs", "complete_record", "load_results", "object_dir", "read_scales", "run_batch",
           "safe_name", "summary_markdown", "summary_row", "write_summary"]
