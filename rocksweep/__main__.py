"""``python -m rocksweep`` (and ``mpiexec -n N python -m mpi4py -m rocksweep run JOB.toml``)."""
import sys

from rocksweep.cli.main import main

sys.exit(main())
