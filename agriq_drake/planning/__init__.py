"""Planning: manipulability maps and the decoupled base placement (paper sec. 3.3)."""
