"""The detector's performance, in theory and by Monte Carlo (the paper's future work: "a
performance analysis of this method ... using a combination of geometric estimates and
performance analyses of the various filters"); `tidemark analyze`, docs/analysis.md."""
