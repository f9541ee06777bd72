"""Evaluation: Theorem 1 (Appendix A), the paper's experiment sweeps (5.1, 5.2, B.5, C, D.1) and episode videos."""
