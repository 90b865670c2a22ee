/* xsclient's entry point; everything lives in the client library (see cli.c). */
#include "client/client.h"

int main(int argc, char **argv)
{
    return xsc_main(argc, argv);
}
