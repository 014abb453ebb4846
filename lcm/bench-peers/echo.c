/*
 * Raw echo responder for lcm/benches/pingpong.rs, written against the official LCM C API only.
 *
 * Every message on PING is republished unchanged on PONG from inside the handler (the usual
 * way a C LCM program answers). Exits with 0 on a message on STOP or after MAX echoes, with 2
 * after IDLE_MS milliseconds without any message (so an orphan never lingers), 1 on errors.
 *
 *   echo [URL [MAX [IDLE_MS]]]      MAX 0 = unlimited (default), IDLE_MS default 10000
 *
 * The bench compiles it with
 *   cc -O2 -I<lcm include dir> echo.c -L<lcm lib dir> -Wl,-rpath,<lcm lib dir> -llcm -o echo
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>

#include <lcm/lcm.h>

typedef struct {
    lcm_t *lcm;
    long echoed;
    int stop;
    int publish_errors;
} echo_t;

static void on_ping(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    (void) channel;
    echo_t *e = user;
    if (lcm_publish(e->lcm, "PONG", rbuf->data, rbuf->data_size) != 0)
        e->publish_errors++;
    e->echoed++;
}

static void on_stop(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    (void) rbuf;
    (void) channel;
    ((echo_t *) user)->stop = 1;
}

int main(int argc, char **argv)
{
    const char *url = argc > 1 ? argv[1] : "udpm://239.255.76.67:7667?ttl=0";
    long max = argc > 2 ? strtol(argv[2], NULL, 10) : 0;
    long idle_ms = argc > 3 ? strtol(argv[3], NULL, 10) : 10000;

    echo_t e = {0};
    e.lcm = lcm_create(url);
    if (!e.lcm) {
        fprintf(stderr, "echo.c: lcm_create(%s) failed\n", url);
        return 1;
    }
    if (!lcm_subscribe(e.lcm, "PING", on_ping, &e) || !lcm_subscribe(e.lcm, "STOP", on_stop, &e)) {
        fprintf(stderr, "echo.c: lcm_subscribe failed\n");
        lcm_destroy(e.lcm);
        return 1;
    }

    int fd = lcm_get_fileno(e.lcm);
    int rc = 0;
    while (!e.stop && (max <= 0 || e.echoed < max)) {
        fd_set fds;
        FD_ZERO(&fds);
        FD_SET(fd, &fds);
        struct timeval tv = {idle_ms / 1000, (idle_ms % 1000) * 1000};
        int n = select(fd + 1, &fds, NULL, NULL, &tv);
        if (n < 0) {
            if (errno == EINTR)
                continue;
            perror("echo.c: select");
            rc = 1;
            break;
        }
        if (n == 0) {
            fprintf(stderr, "echo.c: no message for %ld ms, exiting\n", idle_ms);
            rc = 2;
            break;
        }
        if (lcm_handle(e.lcm) != 0) {
            fprintf(stderr, "echo.c: lcm_handle failed\n");
            rc = 1;
            break;
        }
    }
    if (e.publish_errors) {
        fprintf(stderr, "echo.c: %d lcm_publish calls failed\n", e.publish_errors);
        rc = 1;
    }
    lcm_destroy(e.lcm);
    return rc;
}
