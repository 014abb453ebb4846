/*
 * C initiator for lcm/benches/pingpong.rs: the same ping-pong as the bench's Rust initiator,
 * written against the official LCM C API only, so the results table has official-vs-official
 * next to the Rust rows.
 *
 *   ping URL PAYLOAD_FILE WARMUP TRIPS TIMEOUT_MS
 *
 * PAYLOAD_FILE holds an encoded locoman.robot_state_t (fingerprint, utime, seq, ...); round
 * trip i publishes it on PING with seq (bytes 16..24, big-endian) set to i and waits, with
 * lcm_handle_timeout, for the identical bytes on PONG. Round trip 0 is retried every 50 ms until
 * answered (responder start-up, at most 10 s); then WARMUP unmeasured and TRIPS measured round
 * trips follow. An answer not back within TIMEOUT_MS is counted as lost; answers to earlier
 * round trips are counted as stale and skipped. 20 lost in a row abort (exit 3).
 *
 * stdout, for the bench: "ready_ms X", "lost N", "stale N", "bad N", "warmup_lost N", then
 * one "sample NS" line per measured round trip (nanoseconds, CLOCK_MONOTONIC).
 * stderr: its own summary (min, median, p99, mean in microseconds).
 */
#define _POSIX_C_SOURCE 200809L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <lcm/lcm.h>

#define MAX_CONSECUTIVE_LOST 20

static int64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t) ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static void put_be64(uint8_t *p, int64_t v)
{
    uint64_t u = (uint64_t) v;
    for (int i = 7; i >= 0; i--) {
        p[i] = (uint8_t) u;
        u >>= 8;
    }
}

static int64_t get_be64(const uint8_t *p)
{
    uint64_t u = 0;
    for (int i = 0; i < 8; i++)
        u = (u << 8) | p[i];
    return (int64_t) u;
}

typedef struct {
    const uint8_t *sent;
    uint32_t len;
    int64_t seq;
    int matched;
    int64_t t_recv;
    long stale;
    long bad;
} wait_t;

static void on_pong(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    int64_t t = now_ns();
    (void) channel;
    wait_t *w = user;
    const uint8_t *data = rbuf->data;
    if (rbuf->data_size == w->len && memcmp(data, w->sent, w->len) == 0) {
        if (!w->matched) {
            w->matched = 1;
            w->t_recv = t;
        }
    } else if (rbuf->data_size == w->len && get_be64(data + 16) < w->seq) {
        w->stale++;
    } else {
        w->bad++;
    }
}

/* One round trip: latency in ns, -1 if lost, -2 on an LCM error. */
static int64_t trip(lcm_t *lcm, wait_t *w, uint8_t *buf, int64_t seq, int64_t timeout_ns)
{
    int64_t t0 = now_ns();
    put_be64(buf + 16, seq);
    w->seq = seq;
    w->matched = 0;
    if (lcm_publish(lcm, "PING", buf, w->len) != 0)
        return -2;
    int64_t deadline = t0 + timeout_ns;
    while (!w->matched) {
        int64_t left = deadline - now_ns();
        if (left <= 0)
            return -1;
        int rc = lcm_handle_timeout(lcm, (int) ((left + 999999) / 1000000));
        if (rc < 0)
            return -2;
    }
    return w->t_recv - t0;
}

static int cmp_i64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *) a, y = *(const int64_t *) b;
    return (x > y) - (x < y);
}

/* Linear interpolation between closest ranks (as the bench computes it). */
static double percentile(const int64_t *sorted, long n, double p)
{
    double rank = p * (double) (n - 1);
    long lo = (long) rank;
    long hi = lo + 1 < n ? lo + 1 : lo;
    double f = rank - (double) lo;
    return (double) sorted[lo] + f * (double) (sorted[hi] - sorted[lo]);
}

int main(int argc, char **argv)
{
    if (argc != 6) {
        fprintf(stderr, "usage: ping URL PAYLOAD_FILE WARMUP TRIPS TIMEOUT_MS\n");
        return 2;
    }
    const char *url = argv[1];
    long warmup = strtol(argv[3], NULL, 10);
    long trips = strtol(argv[4], NULL, 10);
    int64_t timeout_ns = strtol(argv[5], NULL, 10) * 1000000;

    static uint8_t buf[65536];
    FILE *f = fopen(argv[2], "rb");
    if (!f) {
        perror("ping.c: payload file");
        return 1;
    }
    size_t len = fread(buf, 1, sizeof buf, f);
    fclose(f);
    if (len < 24 || trips <= 0) {
        fprintf(stderr, "ping.c: payload of %zu bytes (need >= 24) or no trips\n", len);
        return 1;
    }

    lcm_t *lcm = lcm_create(url);
    if (!lcm) {
        fprintf(stderr, "ping.c: lcm_create(%s) failed\n", url);
        return 1;
    }
    wait_t w = {0};
    w.sent = buf;
    w.len = (uint32_t) len;
    if (!lcm_subscribe(lcm, "PONG", on_pong, &w)) {
        fprintf(stderr, "ping.c: lcm_subscribe failed\n");
        lcm_destroy(lcm);
        return 1;
    }

    int rc = 0;
    int64_t *samples = malloc(sizeof(int64_t) * (size_t) trips);
    if (!samples) {
        lcm_destroy(lcm);
        return 1;
    }
    long n = 0, lost = 0, warmup_lost = 0, in_a_row = 0;
    int64_t seq = 0;
    int64_t start = now_ns();
    int64_t t;
    while ((t = trip(lcm, &w, buf, 0, 50000000)) == -1) {
        if (now_ns() - start > 10000000000LL) {
            fprintf(stderr, "ping.c: no answer to the first ping within 10 s\n");
            rc = 1;
            goto out;
        }
    }
    if (t < 0)
        goto lcm_error;
    printf("ready_ms %.1f\n", (double) (now_ns() - start) / 1e6);

    for (long i = 0; i < warmup + trips; i++) {
        t = trip(lcm, &w, buf, ++seq, timeout_ns);
        if (t == -2)
            goto lcm_error;
        if (t == -1) {
            if (i < warmup)
                warmup_lost++;
            else
                lost++;
            if (++in_a_row >= MAX_CONSECUTIVE_LOST) {
                fprintf(stderr, "ping.c: %ld round trips in a row lost, giving up\n", in_a_row);
                rc = 3;
                goto out;
            }
            continue;
        }
        in_a_row = 0;
        if (i >= warmup)
            samples[n++] = t;
    }

    printf("lost %ld\nstale %ld\nbad %ld\nwarmup_lost %ld\n", lost, w.stale, w.bad, warmup_lost);
    for (long i = 0; i < n; i++)
        printf("sample %lld\n", (long long) samples[i]);
    if (n > 0) {
        qsort(samples, (size_t) n, sizeof(int64_t), cmp_i64);
        double sum = 0;
        for (long i = 0; i < n; i++)
            sum += (double) samples[i];
        fprintf(stderr,
                "ping.c: n=%ld lost=%ld min=%.1f median=%.1f p99=%.1f mean=%.1f us\n", n, lost,
                (double) samples[0] / 1e3, percentile(samples, n, 0.5) / 1e3,
                percentile(samples, n, 0.99) / 1e3, sum / (double) n / 1e3);
    }
    goto out;

lcm_error:
    fprintf(stderr, "ping.c: lcm_publish or lcm_handle_timeout failed\n");
    rc = 1;
out:
    free(samples);
    lcm_destroy(lcm);
    return rc;
}
