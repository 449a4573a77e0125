// metrics: being written (learning)
