// tests/test_build_cpp.cpp - the implementation compiled as C++11, one call per section.
#define POLYSIMP_IMPLEMENTATION
#include "polysimp.h"
#include <cstdio>
#include "build_all_sections.h"

int main()
{
    int bad = build_all_sections();
    std::printf("%s build_all_sections (C++)\n", bad ? "FAIL" : "pass");
    std::printf("%d passed, %d failed\n", bad ? 0 : 1, bad ? 1 : 0);
    return bad != 0;
}
