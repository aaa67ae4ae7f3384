// A DTrack finger-tracking client built on A.R.T.'s DTrackSDK (C++), for fingertrack's tests.
//
// Listens on a UDP port through the SDK and prints, for every frame the SDK delivers, what the
// SDK parsed and the finger joints rebuilt by the rule of A.R.T.'s finger-tracking example, as
// one JSON object per line (hand coordinates, mm, 6 decimals):
//
//   {"listening":PORT}                                  once, when the socket is open
//   {"frame":F,"ts":T,"nhand":N,"hands":[{"id":..,"qu":..,"lr":..,"nf":..,"loc":[3],"rot":[9],
//     "fingers":[{"loc":[3],"rot":[9],"radius":r,"lengths":[o,m,i],"angles":[om,mi],
//                 "outer":[3],"middle":[3],"root":[3]}, ...]}, ...]}
//   {"error":"timeout"|"net"|"parse"}                   a failed receive
//   {"done":true,"frames":K,"errors":E}                 at the end
//
// Rebuild rule (A.R.T.'s example): from the tip-sphere centre with the outer phalanx rotation F,
// outer joint = centre + F·(−Lo, 0, 0); M = F·Ry(a_om); middle joint = outer + M·(−Lm, 0, 0);
// I = M·Ry(a_mi); root = middle + I·(−Li, 0, 0); Ry the right-handed rotation about y, rotations
// column by column as DTrack sends them.
//
// Usage: gl_client PORT IDLE_MS MAX_S   (PORT 0: any free port). Ends after IDLE_MS without a
// datagram once one has arrived, or after MAX_S seconds in all.
//
// The SDK itself is not part of this repository: the test compiles this file against it.

#include "DTrackSDK.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace {

struct Mat {
    double m[9];  // column by column: m[row + 3 * column]
};

struct Vec {
    double v[3];
};

Mat product(const Mat& a, const Mat& b) {
    Mat c;
    for (int row = 0; row < 3; row++) {
        for (int col = 0; col < 3; col++) {
            double s = 0.0;
            for (int k = 0; k < 3; k++) s += a.m[row + 3 * k] * b.m[k + 3 * col];
            c.m[row + 3 * col] = s;
        }
    }
    return c;
}

Vec apply(const Mat& a, const Vec& x) {
    Vec y;
    for (int row = 0; row < 3; row++) {
        y.v[row] = a.m[row] * x.v[0] + a.m[row + 3] * x.v[1] + a.m[row + 6] * x.v[2];
    }
    return y;
}

Vec add(const Vec& a, const Vec& b) {
    return Vec{{a.v[0] + b.v[0], a.v[1] + b.v[1], a.v[2] + b.v[2]}};
}

Mat about_y(double degrees) {
    const double a = degrees * M_PI / 180.0;
    const double c = std::cos(a), s = std::sin(a);
    // Columns: (c, 0, −s), (0, 1, 0), (s, 0, c).
    return Mat{{c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c}};
}

void print_numbers(const double* x, int n) {
    std::printf("[");
    for (int i = 0; i < n; i++) std::printf(i ? ",%.6f" : "%.6f", x[i]);
    std::printf("]");
}

void print_vec(const char* key, const Vec& x) {
    std::printf(",\"%s\":", key);
    print_numbers(x.v, 3);
}

void print_finger(const DTrackHand::DTrackFinger& f) {
    Mat outer;
    for (int i = 0; i < 9; i++) outer.m[i] = f.rot[i];
    const Vec centre{{f.loc[0], f.loc[1], f.loc[2]}};
    const Vec outer_joint = add(apply(outer, Vec{{-f.lengthphalanx[0], 0.0, 0.0}}), centre);
    const Mat middle = product(outer, about_y(f.anglephalanx[0]));
    const Vec middle_joint = add(apply(middle, Vec{{-f.lengthphalanx[1], 0.0, 0.0}}), outer_joint);
    const Mat inner = product(middle, about_y(f.anglephalanx[1]));
    const Vec root = add(apply(inner, Vec{{-f.lengthphalanx[2], 0.0, 0.0}}), middle_joint);
    std::printf("{\"loc\":");
    print_numbers(f.loc, 3);
    std::printf(",\"rot\":");
    print_numbers(f.rot, 9);
    std::printf(",\"radius\":%.6f,\"lengths\":", f.radiustip);
    print_numbers(f.lengthphalanx, 3);
    std::printf(",\"angles\":");
    print_numbers(f.anglephalanx, 2);
    print_vec("outer", outer_joint);
    print_vec("middle", middle_joint);
    print_vec("root", root);
    std::printf("}");
}

void print_frame(const DTrackSDK& dt) {
    std::printf("{\"frame\":%u,\"ts\":%.6f,\"nhand\":%d,\"hands\":[", dt.getFrameCounter(), dt.getTimeStamp(), dt.getNumHand());
    for (int i = 0; i < dt.getNumHand(); i++) {
        const DTrackHand* h = dt.getHand(i);
        if (i) std::printf(",");
        if (h == nullptr) {
            std::printf("null");
            continue;
        }
        std::printf("{\"id\":%d,\"qu\":%.6f,\"tracked\":%s,\"lr\":%d,\"nf\":%d,\"loc\":", h->id, h->quality, h->isTracked() ? "true" : "false", h->lr, h->nfinger);
        print_numbers(h->loc, 3);
        std::printf(",\"rot\":");
        print_numbers(h->rot, 9);
        std::printf(",\"fingers\":[");
        for (int j = 0; j < h->nfinger && j < DTRACKSDK_HAND_MAX_FINGER; j++) {
            if (j) std::printf(",");
            print_finger(h->finger[j]);
        }
        std::printf("]}");
    }
    std::printf("]}\n");
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 4) {
        std::fprintf(stderr, "usage: gl_client PORT IDLE_MS MAX_S\n");
        return 2;
    }
    const int port = std::atoi(argv[1]);
    const int idle_ms = std::atoi(argv[2]);
    const double max_s = std::atof(argv[3]);
    DTrackSDK dt(static_cast<unsigned short>(port));
    if (!dt.isDataInterfaceValid()) {
        std::fprintf(stderr, "gl_client: cannot open UDP port %d\n", port);
        return 3;
    }
    std::printf("{\"listening\":%u}\n", static_cast<unsigned>(dt.getDataPort()));
    std::fflush(stdout);
    dt.setDataTimeoutUS(idle_ms * 1000);
    const auto start = std::chrono::steady_clock::now();
    long frames = 0, errors = 0;
    for (;;) {
        const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        if (elapsed > max_s) break;
        if (dt.receive()) {
            frames++;
            print_frame(dt);
            continue;
        }
        const DTrackSDK::Errors e = dt.getLastDataError();
        if (e == DTrackSDK::ERR_TIMEOUT) {
            if (frames > 0) break;
            continue;
        }
        errors++;
        std::printf("{\"error\":\"%s\"}\n", e == DTrackSDK::ERR_NET ? "net" : e == DTrackSDK::ERR_PARSE ? "parse" : "other");
    }
    std::printf("{\"done\":true,\"frames\":%ld,\"errors\":%ld}\n", frames, errors);
    return 0;
}
