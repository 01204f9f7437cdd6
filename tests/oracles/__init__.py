"""Independent reference implementations (numpy and plain Python) of vegplan's compiled kernels.

Each is the straightforward version that a kernel replaced, kept here so that the kernels are
tested against it on generated inputs: ``segment`` (the cost model's line integral), ``moves``
(the 8-neighbour moves of the grid planners) and ``lazyheap`` (the lazy binary heap).
"""
