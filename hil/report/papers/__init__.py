"""One module per seed paper, registered in hil.report.paper.PAPERS."""
