"""The studies layer: the paper's experiments, worst case, regime map, paper claim, faults, region of attraction, reports and Monte-Carlo campaigns."""
