"""benchmarks/tuned_held_out.py writes the tuned pipeline as a --config file that reads back
as the study's pipeline, stages it has none of included."""
from fusionstereo.matching.api import matcher_from_file
from fusionstereo.study.schema import read_study

from fixtures import ROOT, benchmark_module


def test_tuned_pipeline_file_reads_back_as_the_studys(registry, tmp_path):
    tuned_held_out = benchmark_module("tuned_held_out")
    # replace = true: no refiners (the default has five)
    params = read_study(ROOT / "studies" / "paper-radiometric.toml", registry).method["params"]
    assert params["refiners"] is None
    kept = {k: v for k, v in params.items() if v is not None}     # as tuned_pipeline gives it
    path = tmp_path / "tuned.toml"
    tuned_held_out.write_pipeline(path, kept, "the optimum")
    name, read = matcher_from_file(path, registry=registry)
    assert name == "fusion" and read == params
