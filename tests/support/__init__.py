"""What the tests share and that is no test: stand-ins for the fluid and the structure
(``fakes``), factories of the case's dataclasses and of a structure's step (``factories``),
the coupled scenes several modules run (``scenes``), the dam break and its experiments
(``dam_break``), runs of ``fsi.run`` started and killed from a test (``runs``), the script
the MPI tests run under mpirun (``coupling_mpi_script.py``).  ``tests/conftest.py`` holds
the fixtures and ``run_fsi``.  A test module imports from here, never from another test module."""
