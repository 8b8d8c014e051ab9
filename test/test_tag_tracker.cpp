#include <gtest/gtest.h>
int main(int c,char**v){testing::InitGoogleTest(&c,v);return RUN_ALL_TESTS();}
TEST(A,B){}
