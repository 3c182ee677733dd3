cmake_minimum_required(VERSION 3.8)
project(pivot_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Status.msg"
  "msg/StablePose.msg"
  "msg/LambdaInterval.msg"
  "msg/PivotGrasp.msg"
  "msg/TransitionEntry.msg"
  "msg/TransitionMatrix.msg"
  "msg/PlanStep.msg"
  "msg/Plan.msg"
  "msg/PartInfo.msg"
  "msg/PartDetection.msg"
  "msg/PartDetectionArray.msg"
  "msg/PartState.msg"
  "msg/PartStateArray.msg"
  "msg/GripperCommand.msg"
  "msg/MotionStatus.msg"
  "msg/ExecutorState.msg"
  "msg/FeederEvent.msg"
  "msg/FeederStatistics.msg"
  "msg/LockstepAck.msg"
  "srv/ListParts.srv"
  "srv/LoadPart.srv"
  "srv/GetStablePoses.srv"
  "srv/GetTransitionMatrix.srv"
  "srv/PlanReorientation.srv"
  "srv/SetTargetPose.srv"
  "srv/FeederControl.srv"
  "srv/GetStatistics.srv"
  "srv/SpawnPart.srv"
  "srv/RemovePart.srv"
  "srv/ResetWorld.srv"
  "action/FeedPart.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
