// model tests: being written (learning)
