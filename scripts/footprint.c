// What one robot touches per tick, from valgrind lackey's `--trace-mem=yes` trace on stdin (see
// robot-footprint.sh). The trace is cut into ticks at each execution of a boundary instruction
// (the first of the function that starts a robot's tick); per tick the program counts the
// distinct 64-byte lines and 4 KiB pages of code and of data, and attributes them to the
// process's mappings and to the functions that touched them first in the tick.
//
// Why lines: at 1000 robot processes a robot's private data lines (stack, heap, its own shared
// memory) are cold at every tick, evicted by the 999 others, while code lines are shared by all
// robots and stay warm. What a tick costs beyond the wake-up itself follows its data lines.
//
// Usage: footprint MAPS SYMBOLS BASE BOUNDARY WARM_UP_TICKS < trace
//   MAPS           /proc/<pid>/maps of the traced robot
//   SYMBOLS        `nm -C` of the executable
//   BASE           load address of the executable (hex)
//   BOUNDARY       offset of the boundary function in the executable (hex)
//   WARM_UP_TICKS  ticks left out at the start

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { MAX_REGIONS = 4096, MAX_SYMBOLS = 400000, TABLE = 1 << 20 };
enum { STACK, HEAP, ANON, SHM, FILE_BACKED, CLASSES };
static const char *CLASS_NAMES[CLASSES] = {"stack", "heap", "anon", "shm", "file"};

typedef struct {
    uint64_t lo, hi;
    int class;
    int is_exe;
    char name[160];
} Region;

typedef struct {
    uint64_t addr;
    char name[160];
} Symbol;

static Region regions[MAX_REGIONS];
static int n_regions;
static Symbol *symbols;
static int n_symbols;

// Per-tick sets of lines and pages: an open-addressing table whose slots belong to the current
// tick only if their generation is the tick's (no clearing between ticks).
static uint64_t keys[TABLE];
static uint32_t generation_of[TABLE];
static uint32_t generation = 1;

static int first_this_tick(uint64_t key) {
    uint64_t h = (key * 0x9E3779B97F4A7C15ull) >> 44;
    for (;;) {
        if (generation_of[h] != generation) {
            generation_of[h] = generation;
            keys[h] = key;
            return 1;
        }
        if (keys[h] == key) return 0;
        h = (h + 1) & (TABLE - 1);
    }
}

static int region_of(uint64_t a) {
    for (int i = 0; i < n_regions; i++)
        if (a >= regions[i].lo && a < regions[i].hi) return i;
    return -1;
}

static int symbol_of(uint64_t a) {
    int lo = 0, hi = n_symbols - 1, found = -1;
    while (lo <= hi) {
        int mid = (lo + hi) / 2;
        if (symbols[mid].addr <= a) {
            found = mid;
            lo = mid + 1;
        } else {
            hi = mid - 1;
        }
    }
    return found;
}

static int by_address(const void *a, const void *b) {
    uint64_t x = ((const Symbol *)a)->addr, y = ((const Symbol *)b)->addr;
    return x < y ? -1 : x > y;
}

static int read_maps(const char *path, const char *exe_hint) {
    FILE *f = fopen(path, "r");
    if (!f) return -1;
    char line[1024];
    while (n_regions < MAX_REGIONS && fgets(line, sizeof line, f)) {
        uint64_t lo, hi;
        char perms[8], file[512] = "";
        if (sscanf(line, "%lx-%lx %7s %*s %*s %*s %511[^\n]", &lo, &hi, perms, file) < 3) continue;
        char *name = file;
        while (*name == ' ') name++;
        Region *r = &regions[n_regions++];
        r->lo = lo;
        r->hi = hi;
        snprintf(r->name, sizeof r->name, "%s %s", perms, *name ? name : "[anon]");
        r->is_exe = strstr(name, exe_hint) != NULL;
        // Valgrind gives the client's brk heap a mapping of its own (rwx, no name) and puts
        // the client stack near 0x1fff000000.
        if (strstr(name, "[stack]") || lo >= 0x1f00000000ull) r->class = STACK;
        else if (!*name && strcmp(perms, "rwxp") == 0) r->class = HEAP;
        else if (strstr(name, "[heap]")) r->class = HEAP;
        else if (!*name) r->class = ANON;
        else if (strncmp(name, "/dev/shm/", 9) == 0) r->class = SHM;
        else r->class = FILE_BACKED;
    }
    fclose(f);
    return 0;
}

static int read_symbols(const char *path, uint64_t base) {
    FILE *f = fopen(path, "r");
    if (!f) return -1;
    symbols = malloc(sizeof(Symbol) * MAX_SYMBOLS);
    if (!symbols) return -1;
    char line[1024], name[400], type;
    uint64_t addr;
    while (n_symbols < MAX_SYMBOLS && fgets(line, sizeof line, f)) {
        if (sscanf(line, "%lx %c %399[^\n]", &addr, &type, name) != 3) continue;
        if (type != 't' && type != 'T') continue;
        symbols[n_symbols].addr = addr + base;
        snprintf(symbols[n_symbols].name, sizeof symbols[n_symbols].name, "%.159s", name);
        n_symbols++;
    }
    fclose(f);
    qsort(symbols, n_symbols, sizeof(Symbol), by_address);
    return 0;
}

// Totals over the counted ticks.
static double region_code_lines[MAX_REGIONS], region_data_lines[MAX_REGIONS];
static double region_code_pages[MAX_REGIONS], region_data_pages[MAX_REGIONS];
static double function_code_lines[MAX_SYMBOLS], function_data_lines[MAX_SYMBOLS][CLASSES];

int main(int argc, char **argv) {
    if (argc != 6) {
        fprintf(stderr, "usage: footprint MAPS SYMBOLS BASE BOUNDARY WARM_UP_TICKS < trace\n");
        return 2;
    }
    if (read_maps(argv[1], "orchestrator") != 0) {
        perror(argv[1]);
        return 2;
    }
    uint64_t base = strtoull(argv[3], NULL, 16);
    uint64_t boundary = base + strtoull(argv[4], NULL, 16);
    long warm_up = atol(argv[5]);
    if (read_symbols(argv[2], base) != 0) {
        perror(argv[2]);
        return 2;
    }

    long tick = -1, counted = 0;
    double instructions = 0, code_lines = 0, data_lines = 0, code_pages = 0, data_pages = 0;
    long tick_instructions = 0, tick_code_lines = 0, tick_data_lines = 0;
    long tick_code_pages = 0, tick_data_pages = 0;
    int function = -1, region = -1;
    char line[256];
    while (fgets(line, sizeof line, stdin)) {
        // "I  addr,size" for an instruction; " L", " S", " M" for a load, store, modify.
        int is_code = line[0] == 'I';
        if (!is_code && !(line[0] == ' ' && strchr("LSM", line[1]) && line[1])) continue;
        uint64_t a = strtoull(line + 3, NULL, 16);
        int counting = tick >= warm_up;
        if (is_code) {
            if (a == boundary) {
                if (counting) {
                    instructions += tick_instructions;
                    code_lines += tick_code_lines;
                    data_lines += tick_data_lines;
                    code_pages += tick_code_pages;
                    data_pages += tick_data_pages;
                    counted++;
                }
                tick++;
                generation++;
                tick_instructions = tick_code_lines = tick_data_lines = 0;
                tick_code_pages = tick_data_pages = 0;
                counting = tick >= warm_up;
            }
            tick_instructions++;
            region = region_of(a);
            function = (region >= 0 && regions[region].is_exe) ? symbol_of(a) : -1;
            if (first_this_tick((a >> 6) << 2)) {
                tick_code_lines++;
                if (counting && region >= 0) region_code_lines[region]++;
                if (counting && function >= 0) function_code_lines[function]++;
            }
            if (first_this_tick(((a >> 12) << 2) | 1)) {
                tick_code_pages++;
                if (counting && region >= 0) region_code_pages[region]++;
            }
        } else {
            int r = region_of(a);
            if (first_this_tick(((a >> 6) << 2) | 2)) {
                tick_data_lines++;
                if (counting && r >= 0) {
                    region_data_lines[r]++;
                    if (function >= 0) function_data_lines[function][regions[r].class]++;
                }
            }
            if (first_this_tick(((a >> 12) << 2) | 3)) {
                tick_data_pages++;
                if (counting && r >= 0) region_data_pages[r]++;
            }
        }
    }
    if (counted == 0) {
        fprintf(stderr, "no tick after the %ld of warm-up (%ld seen)\n", warm_up, tick);
        return 1;
    }
    double n = (double)counted;
    printf("ticks %ld: per tick %.0f instructions, %.1f code lines, %.1f data lines, "
           "%.1f code pages, %.1f data pages\n",
           counted, instructions / n, code_lines / n, data_lines / n, code_pages / n,
           data_pages / n);

    double by_class[CLASSES] = {0};
    for (int i = 0; i < n_regions; i++) by_class[regions[i].class] += region_data_lines[i];
    printf("data lines per tick by kind of memory:");
    for (int c = 0; c < CLASSES; c++) printf(" %s %.1f", CLASS_NAMES[c], by_class[c] / n);
    printf("\n\n-- per mapping, per tick: code lines, data lines, code pages, data pages\n");
    for (int i = 0; i < n_regions; i++) {
        if (region_code_lines[i] + region_data_lines[i] == 0) continue;
        printf("%7.1f %7.1f %5.1f %5.1f  %lx %s\n", region_code_lines[i] / n,
               region_data_lines[i] / n, region_code_pages[i] / n, region_data_pages[i] / n,
               regions[i].lo, regions[i].name);
    }
    printf("\n-- per function of the executable, per tick: code lines, data lines it touched "
           "first (by kind)\n");
    for (int k = 0; k < 60; k++) {
        int best = -1;
        double best_lines = 0;
        for (int i = 0; i < n_symbols; i++) {
            double lines = function_code_lines[i];
            for (int c = 0; c < CLASSES; c++) lines += function_data_lines[i][c];
            if (lines > best_lines) {
                best_lines = lines;
                best = i;
            }
        }
        if (best < 0) break;
        double data = 0;
        for (int c = 0; c < CLASSES; c++) data += function_data_lines[best][c];
        printf("%6.1f %6.1f [", function_code_lines[best] / n, data / n);
        for (int c = 0; c < CLASSES; c++)
            printf("%s%s %.1f", c ? " " : "", CLASS_NAMES[c], function_data_lines[best][c] / n);
        printf("]  %s\n", symbols[best].name);
        function_code_lines[best] = 0;
        memset(function_data_lines[best], 0, sizeof function_data_lines[best]);
    }
    return 0;
}
