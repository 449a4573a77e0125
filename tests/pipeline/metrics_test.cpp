// metrics tests: written with metrics.cpp
