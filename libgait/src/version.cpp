#include "gait/version.hpp"
