"""A robustness study from one set of keywords, for the tests: those of its plan (hydrostudies.robustness.Study)
and those of its run (hydrostudies.robustness.study) told apart."""
from hydrostudies.robustness import Study, study

#: the keywords of a study's run; every other is its plan's
RUN = ("resume", "scheduler", "workers", "batch", "progress", "figures", "parquet")


def run_study(spec, out, **keywords) -> dict:
    """The summary of the study of ``spec`` into ``out``.

    Returns
    -------
    dict
    """
    run = {k: keywords.pop(k) for k in RUN if k in keywords}
    return study(Study(spec, **keywords), out, **run)
