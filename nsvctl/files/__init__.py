"""What nsvctl reads and writes, and how it verifies what it wrote.

A response as a Parquet file (:mod:`~nsvctl.files.columnar`), standard JSON
(:mod:`~nsvctl.files.jsonio`), the verification of written files
(:mod:`~nsvctl.files.integrity`), gains files (:mod:`~nsvctl.files.gains_file`), the example
files ``nsvctl examples`` writes (:mod:`~nsvctl.files.example_files`), result tables as CSV
and JSON (:mod:`~nsvctl.files.tables`) and the command line's output folders
(:mod:`~nsvctl.files.outputs`).
"""
