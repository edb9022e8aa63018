/* The machine's floor under a 1 kHz loop, without Python or ROS (README, Performance).
 *
 *   cc -O2 -o /tmp/wakeup_floor tools/wakeup_floor.c
 *   /tmp/wakeup_floor sleep 30          # clock_nanosleep(TIMER_ABSTIME) at 1 kHz: lateness
 *   /tmp/wakeup_floor busy 30           # a loop that never sleeps: the gaps in its clock
 *   taskset -c 1 /tmp/wakeup_floor ...  # on one CPU; run a busy one beside a sleeping one
 *                                       # on the same CPU to see an idle vCPU's wake-up cost
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static long long now_ns(void)
{
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec * 1000000000LL + t.tv_nsec;
}

static int cmp(const void * a, const void * b)
{
  long long x = *(const long long *)a, y = *(const long long *)b;
  return (x > y) - (x < y);
}

static void busy(double seconds)
{
  const long long th[4] = {200000, 500000, 1000000, 5000000};
  long n[4] = {0};
  long long sum[4] = {0}, max = 0, start = now_ns(), last = start;
  const long long end = start + (long long)(seconds * 1e9);
  while (last < end) {
    long long t = now_ns(), gap = t - last;
    for (int i = 0; i < 4; i++) {
      if (gap > th[i]) {n[i]++; sum[i] += gap;}
    }
    if (gap > max) {max = gap;}
    last = t;
  }
  for (int i = 0; i < 4; i++) {
    printf("gaps > %.1f ms: %ld, %.3f %% of the time\n", th[i] / 1e6, n[i],
      100.0 * sum[i] / (double)(last - start));
  }
  printf("max %.2f ms over %.0f s\n", max / 1e6, (last - start) / 1e9);
}

static void sleeper(double seconds)
{
  const long long period = 1000000, end = now_ns() + (long long)(seconds * 1e9);
  long n = 0, over[3] = {0};
  long long * late = malloc(sizeof(long long) * (size_t)(seconds * 1000 + 10));
  for (long long next = now_ns() + period; next < end; next += period) {
    struct timespec ts = {next / 1000000000LL, next % 1000000000LL};
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
    long long l = now_ns() - next;
    late[n++] = l;
    over[0] += l > 100000;
    over[1] += l > 500000;
    over[2] += l > 1000000;
    if (l > period) {next += (l / period) * period;}  /* skip the ticks missed */
  }
  qsort(late, n, sizeof(long long), cmp);
  printf("%ld cycles: p50 %.1f us, p99 %.1f us, p99.9 %.1f us, max %.3f ms; later than "
    "0.1 ms %.3f %%, 0.5 ms %.3f %%, 1 ms %.3f %%\n", n, late[n / 2] / 1e3,
    late[n * 99 / 100] / 1e3, late[n * 999 / 1000] / 1e3, late[n - 1] / 1e6,
    100.0 * over[0] / n, 100.0 * over[1] / n, 100.0 * over[2] / n);
  free(late);
}

int main(int argc, char ** argv)
{
  if (argc != 3 || (strcmp(argv[1], "busy") && strcmp(argv[1], "sleep"))) {
    fprintf(stderr, "usage: %s busy|sleep SECONDS\n", argv[0]);
    return 2;
  }
  if (!strcmp(argv[1], "busy")) {busy(atof(argv[2]));} else {sleeper(atof(argv[2]));}
  return 0;
}
