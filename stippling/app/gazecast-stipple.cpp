#include <cstdio>
int main() {
  std::fprintf(stderr, "gazecast-stipple: not implemented yet\n");
  return 2;
}
