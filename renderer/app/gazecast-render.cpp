#include <cstdio>
int main() {
  std::fprintf(stderr, "gazecast-render: not implemented yet\n");
  return 2;
}
