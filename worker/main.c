/* xsworker: see cli.c. */
#include "worker/cli.h"

int main(int argc, char **argv)
{
    return xs_worker_main(argc, argv);
}
