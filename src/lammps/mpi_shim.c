/* The few MPI calls peribridge makes itself (src/lammps/mpi.rs), compiled by build.rs against
 * the mpi.h of the MPI that LAMMPS links, so that both sides use one libmpi. Communicators
 * cross the boundary as Fortran handles (MPI_Fint), the form `lammps_get_mpi_comm` returns:
 * an int in every MPI, where an MPI_Comm is an int in MPICH and a pointer in Open MPI. Every
 * function returns an MPI error code (MPI_SUCCESS = 0) or -1 when MPI is not initialised. */
#include <mpi.h>
#include <unistd.h>

static int ready(void) {
    int init = 0, fin = 0;
    MPI_Initialized(&init);
    MPI_Finalized(&fin);
    return init && !fin;
}

/* Whether this library's MPI is initialised and not finalised; MPI_COMM_WORLD's handle. */
int pb_mpi_state(int *initialised, int *world) {
    *initialised = ready();
    *world = (int)MPI_Comm_c2f(MPI_COMM_WORLD);
    return 0;
}

int pb_mpi_rank_size(int comm, int *rank, int *size) {
    if (!ready()) return -1;
    MPI_Comm c = MPI_Comm_f2c((MPI_Fint)comm);
    int e = MPI_Comm_rank(c, rank);
    return e ? e : MPI_Comm_size(c, size);
}

int pb_mpi_send(int comm, const double *buf, int n, int dest, int tag) {
    if (!ready()) return -1;
    return MPI_Send(buf, n, MPI_DOUBLE, dest, tag, MPI_Comm_f2c((MPI_Fint)comm));
}

/* The length in doubles of the next message from `source` with `tag` (blocks until it comes). */
int pb_mpi_probe(int comm, int source, int tag, int *n) {
    if (!ready()) return -1;
    MPI_Status st;
    int e = MPI_Probe(source, tag, MPI_Comm_f2c((MPI_Fint)comm), &st);
    return e ? e : MPI_Get_count(&st, MPI_DOUBLE, n);
}

int pb_mpi_recv(int comm, double *buf, int n, int source, int tag) {
    if (!ready()) return -1;
    return MPI_Recv(buf, n, MPI_DOUBLE, source, tag, MPI_Comm_f2c((MPI_Fint)comm), MPI_STATUS_IGNORE);
}

/* Logical or of `flag` over the communicator. */
int pb_mpi_any(int comm, int flag, int *out) {
    if (!ready()) return -1;
    return MPI_Allreduce(&flag, out, 1, MPI_INT, MPI_LOR, MPI_Comm_f2c((MPI_Fint)comm));
}

int pb_mpi_library(char *buf, int len) {
    char v[MPI_MAX_LIBRARY_VERSION_STRING];
    int n = 0;
    int e = MPI_Get_library_version(v, &n);
    if (e) return e;
    int i = 0;
    for (; i < n && i < len - 1 && v[i]; i++) buf[i] = v[i];
    buf[i] = 0;
    return 0;
}

/* Under a launcher: MPI initialised here, before LAMMPS (which then uses it as it finds it),
 * and peribridge's own communicator, a duplicate of MPI_COMM_WORLD, so that its agreements
 * never meet LAMMPS's collectives. */
int pb_mpi_start(int *control, int *rank, int *size) {
    int init = 0, provided = 0;
    MPI_Initialized(&init);
    if (!init) {
        int e = MPI_Init_thread(NULL, NULL, MPI_THREAD_SINGLE, &provided);
        if (e) return e;
    }
    MPI_Comm c;
    int e = MPI_Comm_dup(MPI_COMM_WORLD, &c);
    if (e) return e;
    *control = (int)MPI_Comm_c2f(c);
    MPI_Comm_rank(c, rank);
    return MPI_Comm_size(c, size);
}

/* The largest of each of the `n` ints `in` over the ranks into `out`. A rank that fails
 * (in[0] != 0) waits at most `timeout` seconds for the others and returns 1 (0 when all came):
 * the others are then inside a collective of LAMMPS's that it will never enter. */
int pb_mpi_finish(int control, const int *in, int *out, int n, double timeout) {
    if (!ready()) return -1;
    MPI_Request req;
    int e = MPI_Iallreduce(in, out, n, MPI_INT, MPI_MAX, MPI_Comm_f2c((MPI_Fint)control), &req);
    if (e) return e;
    double t0 = MPI_Wtime();
    for (;;) {
        int done = 0;
        e = MPI_Test(&req, &done, MPI_STATUS_IGNORE);
        if (e || done) return e;
        if (in[0] != 0 && MPI_Wtime() - t0 > timeout) return 1;
        usleep(1000);
    }
}

/* Ends every rank of the job with `code`. */
int pb_mpi_abort(int code) {
    return MPI_Abort(MPI_COMM_WORLD, code);
}

/* Rank 0's `n` bytes on every rank. */
int pb_mpi_bcast_bytes(int comm, char *buf, int n) {
    if (!ready()) return -1;
    return MPI_Bcast(buf, n, MPI_BYTE, 0, MPI_Comm_f2c((MPI_Fint)comm));
}
