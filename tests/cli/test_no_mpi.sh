#!/usr/bin/env bash
# A build without MPI (AVMAP_MPI=OFF) runs as one process as always, and,
# launched as several (mpirun's environment), refuses to run the job once per
# process. Usage: test_no_mpi.sh AVMAP_BINARY WORK_DIR
set -u
avmap=$1
work=$2
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
rm -rf "$work" && mkdir -p "$work" && cd "$work" || exit 1
printf '1,2\n2,3\n8,9\n9,8\n1,1\n9,9\n' > x.csv
if "$avmap" -q hmm fit --data x.csv -N 2 -o one.npz > one.log 2>&1 && [ -s one.npz ]; then
  pass "without MPI, one process trains as always"
else
  failed "one process without MPI"; cat one.log
fi
expect_error "launched as 2 processes without MPI" "launched as one of 2 processes (mpirun or srun), but this avmap was built without MPI" \
  out.npz env OMPI_COMM_WORLD_SIZE=2 "$avmap" hmm fit --data x.csv -N 2 -o out.npz
finish
